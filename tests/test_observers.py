"""The observer objects: the paper's family K(α) = K₀ + αK₁ and the closed loop (7)."""

from __future__ import annotations

import numpy as np
import pytest

from designkit.feedback import maillot_law
from designkit.observers import ClosedLoop, ConstantGainObserver, Observer, paper_gain, validate_alpha
from designkit.problems import drone


@pytest.mark.parametrize("alpha", [0.5, 3.0, 30.0])
def test_paper_family_is_the_papers_gain(alpha: float) -> None:
    sysm = drone().system
    obs = ConstantGainObserver.paper(sysm)
    # Section 2.2: K' = (α, 2, 0), and K C = A' + α e₁₁ (Section 3.1)
    np.testing.assert_array_equal(obs.at(alpha).ravel(), [alpha, 2.0, 0.0])
    e11 = np.zeros((3, 3))
    e11[0, 0] = 1.0
    np.testing.assert_array_equal(obs.at(alpha) @ sysm.C, sysm.A.T + alpha * e11)
    np.testing.assert_array_equal(paper_gain(sysm, alpha), obs.at(alpha))


@pytest.mark.parametrize("u", [-1.0, 0.0, 0.3, 1.0])
def test_error_matrix_symmetric_part_is_identity_10(u: float) -> None:
    # (10): the symmetric part of A + uB − KC is −α e₁₁ for every u.
    obs = ConstantGainObserver.paper(drone().system)
    M = obs.error_matrix(u, 2.0)
    e11 = np.zeros((3, 3))
    e11[0, 0] = 1.0
    np.testing.assert_array_equal((M + M.T) / 2, -2.0 * e11)


def test_fixed_gain_does_not_depend_on_alpha() -> None:
    sysm = drone().system
    obs = ConstantGainObserver.fixed(sysm, [1.0, 2.0, 3.0])
    assert not obs.depends_on_alpha
    np.testing.assert_array_equal(obs.at(0.1), obs.at(10.0))
    assert ConstantGainObserver.paper(sysm).depends_on_alpha


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), "3", True, None])
def test_alpha_is_validated_once(bad: object) -> None:
    with pytest.raises(ValueError, match="alpha"):
        validate_alpha(bad)


@pytest.mark.parametrize("K", [[1.0, 2.0], [[1.0, float("nan"), 0.0]], "abc"])
def test_bad_gain_is_a_value_error(K: object) -> None:
    with pytest.raises(ValueError, match="K"):
        ConstantGainObserver.fixed(drone().system, K)


def test_closed_loop_validates_and_exposes_the_gain() -> None:
    prob = drone()
    law = maillot_law(1.0)
    loop = ClosedLoop.paper(prob, law, 3)
    assert isinstance(loop.observer, Observer)
    assert loop.alpha == 3.0 and isinstance(loop.alpha, float)
    np.testing.assert_array_equal(loop.K.ravel(), [3.0, 2.0, 0.0])
    np.testing.assert_array_equal(loop.error_matrix(1.0), loop.observer.error_matrix(1.0, 3.0))
    with pytest.raises(ValueError, match="alpha"):
        ClosedLoop.paper(prob, law, -1.0)
    with pytest.raises(ValueError, match="u_max"):
        ClosedLoop.paper(prob, maillot_law(2.0), 1.0)
    other = drone(2.0).system
    with pytest.raises(ValueError, match="another system"):
        ClosedLoop(prob, law, ConstantGainObserver.paper(other), 1.0)
