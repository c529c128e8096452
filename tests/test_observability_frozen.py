"""Frozen-input observability of (5) and the error pair of Section 3.1, against closed forms."""

import numpy as np
import pytest

from designkit import StateAffineSystem
from designkit.observability import (
    error_pair_observability,
    frozen_observability,
    frozen_rank,
    pair_observability,
    rank_scan,
)
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.problems import drone

# the paper's matrices of (5), typed from Section 2.1 (independent of the derivation in designkit)
A_PAPER = np.array([[0, 2, 0], [0, 0, 0], [0, 0, 0]], float)
B_PAPER = np.array([[0, 0, 0], [0, 0, 1], [0, -1, 0]], float)
C_PAPER = np.array([[1, 0, 0]], float)


@pytest.mark.parametrize("u", [-1.0, -0.37, 0.0, 1e-3, 0.5, 1.0])
def test_drone_singular_values_match_closed_form(u):
    # O(u) = [C; C(A+uB); C(A+uB)²] = [[1,0,0],[0,2,0],[0,0,2u]] by hand, so σ = {2, 1, 2|u|}
    res = frozen_observability(drone(1.0).system, u)
    expected = np.sort([1.0, 2.0, 2.0 * abs(u)])[::-1]
    np.testing.assert_allclose(res.singular_values, expected, atol=1e-14)
    assert res.rank == (2 if u == 0.0 else 3)
    assert frozen_rank(drone(1.0).system, u) == res.rank


def test_rank_scan_dips_only_at_zero():
    scan = rank_scan(drone(1.0).system, 201)
    np.testing.assert_allclose(scan.sigma_min, np.minimum(1.0, 2 * np.abs(scan.u)), atol=1e-14)
    assert set(scan.u[scan.rank < 3].tolist()) == {0.0}


@pytest.mark.parametrize("alpha", [0.5, 3.0, 30.0])
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_error_pair_is_the_papers_matrix_and_is_observable(alpha, sign):
    system = drone(1.0).system
    u = sign * system.u_max
    (res,) = error_pair_observability(ConstantGainObserver.paper(system), alpha, [u])
    # a bare system is the paper's family (exact K₀ = A'C', K₁ = C'): the same numbers, bit for bit
    (bare,) = error_pair_observability(system, alpha, [u])
    np.testing.assert_array_equal(bare.eigenvalues, res.eigenvalues)
    assert bare.to_dict() == res.to_dict()
    e11 = np.zeros((3, 3))
    e11[0, 0] = 1.0
    M_paper = A_PAPER - A_PAPER.T + u * B_PAPER - alpha * e11  # Section 3.1
    M = system.A + u * system.B - ConstantGainObserver.paper(system).at(alpha) @ system.C
    np.testing.assert_allclose(M, M_paper, atol=1e-15)
    assert res.pair.observable
    # char. polynomial of M_paper by hand: λ³ + αλ² + (4 + u²)λ + αu²  (Routh–Hurwitz stable)
    roots = np.roots([1.0, alpha, 4.0 + u * u, alpha * u * u])
    np.testing.assert_allclose(np.sort_complex(res.eigenvalues), np.sort_complex(roots), atol=1e-9)
    assert res.max_real_part < 0


def test_output_injection_does_not_change_observability():
    # rank obsv(A + uB − KC, C) = rank obsv(A + uB, C) for every K (same row space)
    rng = np.random.default_rng(3)
    for _ in range(30):
        n, p = int(rng.integers(2, 5)), int(rng.integers(1, 3))
        A = rng.integers(-2, 3, (n, n)).astype(float)
        C = rng.integers(-1, 2, (p, n)).astype(float)
        if rng.random() < 0.5:  # force some unobservable pairs
            A[:, -1] = 0.0
            A[-1, :-1] = 0.0
            C[:, -1] = 0.0
        K = rng.normal(size=(n, p))
        assert pair_observability(A - K @ C, C).rank == pair_observability(A, C).rank


@pytest.mark.parametrize(
    "A, C, fragment",
    [
        (np.zeros((3, 2)), np.zeros((1, 3)), "A must be square"),
        (np.zeros((3, 3)), np.zeros((1, 2)), "C must have 3 columns"),
        ([[0, np.nan], [0, 0]], [[1, 0]], "A has non-finite"),
        ("abc", [[1, 0]], "A must be a numeric array"),
    ],
)
def test_pair_observability_names_the_bad_argument(A, C, fragment):
    with pytest.raises(ValueError) as info:
        pair_observability(A, C)
    assert fragment in str(info.value)


def test_frozen_input_outside_bounds_is_an_error_unless_asked():
    system = drone(1.0).system
    with pytest.raises(ValueError, match=r"u=1.5 is outside the input bounds"):
        frozen_observability(system, 1.5)
    assert frozen_observability(system, 1.5, check_bounds=False).rank == 3
    with pytest.raises(ValueError, match="u must be finite"):
        frozen_observability(system, np.inf, check_bounds=False)
    with pytest.raises(ValueError, match="system must be a StateAffineSystem"):
        frozen_observability(np.eye(3), 0.5)
    with pytest.raises(ValueError, match="u_grid"):
        rank_scan(system, 1)
    with pytest.raises(ValueError, match="alpha"):
        error_pair_observability(ConstantGainObserver.paper(system), -1.0)
    with pytest.raises(ValueError, match="alpha"):
        error_pair_observability(system, -1.0)  # a bare system: the paper's family
    with pytest.raises(ValueError, match="observer must be an observer"):
        error_pair_observability(np.eye(3), 1.0)


def test_multi_output_rank():
    # two outputs measuring z1 and z3 of a chain: observable without input
    s = StateAffineSystem(A=[[0, 1, 0], [0, 0, 0], [0, 0, 0]], B=np.zeros((3, 3)), b=np.zeros(3),
                          C=[[1, 0, 0], [0, 0, 1]], u_min=-1, u_max=1)
    res = frozen_observability(s, 0.0)
    assert res.rank == 3 and res.singular_values.shape == (3,)
