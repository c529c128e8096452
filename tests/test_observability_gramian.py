"""Gramians of (C, A + u(t)B): Magnus/Van Loan route vs the Gramian ODE and expm quadrature."""

import numpy as np
import pytest
from scipy.integrate import quad_vec, solve_ivp
from scipy.linalg import expm

from designkit.analysis.loop_input import closed_loop_input
from designkit.feedback import smooth_step_law
from designkit.observability import observability_gramian, sliding_gramian
from designkit.problems import drone


def _gramian_ode(system, u, t0, T):
    """Direct integration of Φ̇ = M(t)Φ, Ẇ = Φ'C'CΦ from Φ = I, W = 0 (DOP853, tol 1e-12)."""
    n = system.n
    Q = system.C.T @ system.C

    def rhs(t, w):
        Phi = w[: n * n].reshape(n, n)
        M = system.A + u(t) * system.B
        return np.concatenate([(M @ Phi).ravel(), (Phi.T @ Q @ Phi).ravel()])

    w0 = np.concatenate([np.eye(n).ravel(), np.zeros(n * n)])
    sol = solve_ivp(rhs, (t0, t0 + T), w0, method="DOP853", rtol=1e-12, atol=1e-12)
    return sol.y[n * n:, -1].reshape(n, n)


@pytest.mark.parametrize("u", [-1.0, 0.3, 1.0])
def test_constant_input_matches_expm_quadrature(u):
    system = drone(1.0).system
    M = system.frozen(u)
    Q = system.C.T @ system.C
    W_ref, err = quad_vec(lambda s: expm(M.T * s) @ Q @ expm(M * s), 0.0, 2.5, epsabs=1e-13,
                          epsrel=1e-13)
    W = observability_gramian(system, u, 0.0, 2.5, steps=10)  # exact for constant u
    np.testing.assert_allclose(W, W_ref, rtol=1e-11, atol=1e-12)


def test_frozen_zero_input_gramian_is_singular_along_z3():
    # at u ≡ 0 the pair is unobservable (singular set {0}); e₃ spans the kernel of W
    W = observability_gramian(drone(1.0).system, 0.0, 0.0, 3.0)
    np.testing.assert_allclose(W[:, 2], 0.0, atol=1e-14)
    # closed form: Φ = I + sA, CΦ = (1, 2s, 0): W = [[T, T², 0], [T², 4T³/3, 0], [0, 0, 0]]
    T = 3.0
    np.testing.assert_allclose(W, [[T, T**2, 0], [T**2, 4 * T**3 / 3, 0], [0, 0, 0]], rtol=1e-13)


def u_smooth(t):
    return 0.9 * np.sin(1.3 * t) + 0.05 * np.cos(3.1 * t)


def test_time_varying_input_matches_gramian_ode():
    system = drone(1.0).system
    sg = sliding_gramian(system, u_smooth, 0.0, 8.0, 2.0, step=0.01, stride=150)
    assert sg.t_start.size == 5
    for t0, W in zip(sg.t_start, sg.gramians, strict=True):
        W_ref = _gramian_ode(system, u_smooth, float(t0), 2.0)
        np.testing.assert_allclose(W, W_ref, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(W, W.T, atol=0)
        assert np.linalg.eigvalsh(W)[0] > 0  # u ≢ 0 on the window: observable


def test_magnus_scheme_is_fourth_order():
    system = drone(1.0).system
    W_ref = _gramian_ode(system, u_smooth, 0.3, 2.0)
    errs = [np.max(np.abs(observability_gramian(system, u_smooth, 0.3, 2.0, steps=k) - W_ref))
            for k in (10, 20)]
    assert 10.0 < errs[0] / errs[1] < 22.0  # 2⁴ = 16


def test_lambda_min_dips_where_u_crosses_zero():
    system = drone(1.0).system
    sg = sliding_gramian(system, np.sin, 0.0, 12.0, 1.0, step=0.01)
    # window centred on the zero of sin at π vs centred on its maximum at π/2
    lam = np.interp([np.pi, np.pi / 2], sg.t_center, sg.lambda_min)
    assert lam[0] < 0.2 * lam[1]
    # local minima of λ_min sit within a window length of the zeros π, 2π, 3π
    k = np.nonzero((sg.lambda_min[1:-1] < sg.lambda_min[:-2]) & (sg.lambda_min[1:-1] < sg.lambda_min[2:]))[0]
    centres = sg.t_center[k + 1]
    for c in centres:
        assert np.min(np.abs(c - np.pi * np.arange(1, 4))) < 0.5


def test_sampled_input_is_interpolated():
    system = drone(1.0).system
    t = np.linspace(0.0, 5.0, 5001)
    W_samples = observability_gramian(system, (t, u_smooth(t)), 1.0, 2.0, steps=200)
    W_exact = observability_gramian(system, u_smooth, 1.0, 2.0, steps=200)
    np.testing.assert_allclose(W_samples, W_exact, rtol=1e-5)


def test_gramian_bad_input():
    system = drone(1.0).system
    with pytest.raises(ValueError, match="input bounds"):
        observability_gramian(system, 2.0, 0.0, 1.0)
    observability_gramian(system, 2.0, 0.0, 1.0, check_bounds=False)
    with pytest.raises(ValueError, match="T must be a positive"):
        observability_gramian(system, 0.5, 0.0, 0.0)
    with pytest.raises(ValueError, match="window=5 is longer"):
        sliding_gramian(system, 0.5, 0.0, 4.0, 5.0)
    with pytest.raises(ValueError, match="strictly increasing"):
        observability_gramian(system, ([0.0, 0.0, 1.0], [0.1, 0.2, 0.3]), 0.0, 1.0)
    with pytest.raises(ValueError, match="exceeds the input samples"):
        sliding_gramian(system, (np.array([0.0, 1.0]), np.array([0.1, 0.2])), 0.0, 3.0, 1.0)
    with pytest.raises(ValueError, match="u must be a number"):
        observability_gramian(system, "fast", 0.0, 1.0)


def test_closed_loop_input_scipy_path_is_consistent():
    prob = drone(1.0)
    law = smooth_step_law(prob)
    loop = closed_loop_input(prob, law, 3.0, t_final=6.0, n_samples=601, engine="scipy")
    assert loop.engine == "scipy" and loop.status == "ok"
    # u(t) = u(ẑ₂, ẑ₃) and the plant stays on the invariant manifold z₁ = z₂² + z₃² of (5)
    np.testing.assert_allclose(loop.u, law(loop.zhat[:, 1], loop.zhat[:, 2]), atol=0)
    np.testing.assert_allclose(loop.z[:, 0], loop.z[:, 1] ** 2 + loop.z[:, 2] ** 2, rtol=1e-8)
    # z(0) from (3, 5, π/4) by (3): x̃ = (3 + 5)/√2, ỹ = (5 − 3)/√2
    np.testing.assert_allclose(loop.z[0], [34.0, 8 / np.sqrt(2), 2 / np.sqrt(2)], rtol=1e-14)
    np.testing.assert_allclose(loop.signal()(loop.t[::50]), loop.u[::50], atol=1e-12)
    with pytest.raises(ValueError, match="alpha"):
        closed_loop_input(prob, law, 0.0)
    with pytest.raises(ValueError, match="engine"):
        closed_loop_input(prob, law, 1.0, engine="matlab")
    # a simulator that refuses its input is an error, not a silent switch to the scipy path
    with pytest.raises(ValueError, match="engine"):
        closed_loop_input(prob, law, 1.0, t_final=1.0, simulator_options={"engine": "bogus"})


@pytest.mark.parametrize("scale", [1e-3, 0.2, 5.0])
def test_batched_exponential_matches_scipy(scale):
    from designkit.observability.gramian import expm_batch

    X = np.random.default_rng(5).normal(size=(20, 6, 6)) * scale
    R = np.array([expm(x) for x in X])
    np.testing.assert_allclose(expm_batch(X), R, rtol=1e-12, atol=1e-13 * np.abs(R).max())


def test_shared_simulator_and_reference_path_give_the_same_input():
    # two integrators of (7): the shared DOPRI5 engine (numpy path) and scipy DOP853 here
    prob = drone(1.0)
    law = smooth_step_law(prob)
    ref = closed_loop_input(prob, law, 3.0, t_final=4.0, n_samples=401, engine="scipy")
    dk = closed_loop_input(prob, law, 3.0, t_final=4.0, n_samples=401, engine="designkit",
                           simulator_options={"engine": "numpy"})
    assert dk.engine == "designkit"
    np.testing.assert_allclose(dk.z, ref.z, atol=1e-5)
    np.testing.assert_allclose(dk.u, ref.u, atol=1e-5)
