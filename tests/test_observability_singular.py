"""The exact singular input set against a dense numerical scan of σ_min(obsv(A + uB, C))."""

import numpy as np
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from designkit import StateAffineSystem
from designkit.observability import singular_inputs
from designkit.problems import drone


def _obsv(M, C):
    n = M.shape[0]
    rows = [C]
    for _ in range(n - 1):
        rows.append(rows[-1] @ M)
    return np.vstack(rows)


def _sv(system, u):
    return np.linalg.svd(_obsv(system.A + u * system.B, system.C), compute_uv=False)


def test_drone_singular_set_is_exactly_zero():
    s = singular_inputs(drone(1.0).system)
    assert s.values == (0.0,) and s.exact == (sp.Integer(0),)
    assert not s.never_observable and s.in_bounds == (0.0,)


def test_always_and_never_observable():
    chain = StateAffineSystem(A=[[0, 1], [0, 0]], B=np.zeros((2, 2)), b=np.zeros(2), C=[[1, 0]],
                              u_min=-1, u_max=1)
    s = singular_inputs(chain)
    assert s.values == () and not s.never_observable
    # z2 never reaches the output: unobservable for every u, flagged, not an empty list
    blind = StateAffineSystem(A=[[1, 0], [0, 2]], B=[[3, 0], [0, 1]], b=np.zeros(2), C=[[1, 0]],
                              u_min=-1, u_max=1)
    s = singular_inputs(blind)
    assert s.never_observable and s.generic_rank == 1 and s.contains(0.123)


def test_exact_roots_rational_and_irrational():
    # C = (1, 0), A + uB = [[0, u − 2], [1, 0]]: O(u) = [[1, 0], [0, u − 2]], det = u − 2
    s = StateAffineSystem(A=[[0, -2], [1, 0]], B=[[0, 1], [0, 0]], b=np.zeros(2), C=[[1, 0]],
                          u_min=-3, u_max=3)
    assert singular_inputs(s).exact == (sp.Integer(2),)
    # C = (1, 0, 0), A + uB = [[0, 1, u], [0, 0, −2], [0, −1, 0]]: rows C, CM = (0, 1, u),
    # CM² = (0, −u, −2), det O(u) = u² − 2, singular set {−√2, √2}
    s3 = StateAffineSystem(A=[[0, 1, 0], [0, 0, -2], [0, -1, 0]], B=[[0, 0, 1], [0, 0, 0], [0, 0, 0]],
                           b=np.zeros(3), C=[[1, 0, 0]], u_min=-2, u_max=2)
    res3 = singular_inputs(s3)
    assert res3.exact == (-sp.sqrt(2), sp.sqrt(2))
    np.testing.assert_allclose(res3.values, [-np.sqrt(2), np.sqrt(2)], rtol=1e-15)
    for v in res3.values:
        assert _sv(s3, v)[-1] < 1e-12


integer_entries = st.integers(min_value=-2, max_value=2)


@st.composite
def bilinear_systems(draw):
    n = draw(st.integers(min_value=2, max_value=3))
    p = draw(st.integers(min_value=1, max_value=2))
    A = np.array(draw(st.lists(integer_entries, min_size=n * n, max_size=n * n)), float).reshape(n, n)
    B = np.array(draw(st.lists(integer_entries, min_size=n * n, max_size=n * n)), float).reshape(n, n)
    C = np.array(draw(st.lists(integer_entries, min_size=p * n, max_size=p * n)), float).reshape(p, n)
    if not C.any():
        C[0, 0] = 1.0
    return StateAffineSystem(A=A, B=B, b=np.zeros(n), C=C, u_min=-4.0, u_max=4.0)


SCAN = np.linspace(-4.0, 4.0, 1601)
AWAY = 0.05  # distance from the exact set beyond which σ_min must be bounded below
FLOOR = 1e-6


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(bilinear_systems())
def test_singular_set_matches_dense_scan(system):
    res = singular_inputs(system)
    # the Cauchy–Binet route (real roots of det O'O) gives the same exact set
    gram = singular_inputs(system, method="gram")
    assert gram.never_observable == res.never_observable
    np.testing.assert_allclose(gram.values, res.values, rtol=1e-12, atol=1e-12)
    M = system.A[None] + SCAN[:, None, None] * system.B[None]
    rows = [np.broadcast_to(system.C, (SCAN.size,) + system.C.shape)]
    for _ in range(system.n - 1):
        rows.append(rows[-1] @ M)
    sig = np.linalg.svd(np.concatenate(rows, axis=1), compute_uv=False)
    smin, smax = sig[:, -1], sig[:, 0]
    if res.never_observable:
        # unobservable for every u: the scan never leaves round-off level
        assert np.all(smin <= 1e-9 * np.maximum(1.0, smax))
        return
    # 1) at each exact singular input the pair really loses rank (σ_min at round-off)
    for v in res.values:
        sv = _sv(system, v)
        assert sv[-1] <= 1e-9 * max(1.0, sv[0]), (v, sv)
    # 2) away from the exact set, σ_min on the scan is bounded below
    roots = np.array(res.values)
    dist = (np.min(np.abs(SCAN[:, None] - roots[None, :]), axis=1) if roots.size
            else np.full(SCAN.size, np.inf))
    away = dist > AWAY
    assert np.all(smin[away] > FLOOR), (res.values, SCAN[away][np.argmin(smin[away])])
    # 3) every dip of the scan close to 0 lies next to an exact singular input (completeness)
    dips = smin <= 1e-9 * np.maximum(1.0, smax)
    assert np.all(dist[dips] <= 2 * (SCAN[1] - SCAN[0]))
