"""Simulator: tableau, invariants of (7), state-feedback path, events, noise, monitor, inputs, CLI."""

from __future__ import annotations

import dataclasses
import json
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy import stats
from scipy.integrate import cumulative_simpson, solve_ivp

from designkit.feedback import maillot_law, smooth_step_law
from designkit.problems import drone
from designkit.simulation import (
    basin_statistics,
    estimate_basin,
    sample_initial_states,
    simulate,
    simulate_batch,
    simulate_feedback_batch,
    wilson_interval,
    z_from_reduced,
)
from designkit.simulation import tableau as tb
from designkit.simulation.numpy_path import gauss_noise


@pytest.fixture(scope="module")
def P():
    return drone(1.0)


@pytest.fixture(scope="module")
def law(P):
    return maillot_law(P)


def _states(P, n, seed):
    return sample_initial_states(P, n, half_width=10.0, sigma=3.0, seed=seed)


# --------------------------------------------------------------------------------------------
# tableau
# --------------------------------------------------------------------------------------------


def test_dopri5_order_conditions() -> None:
    """Order conditions up to 5 for B and up to 4 for B4, row sums, FSAL, dense output at θ = 1."""
    c, A, B, B4 = tb.C, tb.A, tb.B, tb.B4
    assert np.allclose(A.sum(axis=1), c, atol=1e-15)
    conds5 = [
        (B.sum(), 1), (B @ c, Fraction(1, 2)), (B @ c**2, Fraction(1, 3)), (B @ (A @ c), Fraction(1, 6)),
        (B @ c**3, Fraction(1, 4)), (B @ (c * (A @ c)), Fraction(1, 8)), (B @ (A @ c**2), Fraction(1, 12)),
        (B @ (A @ (A @ c)), Fraction(1, 24)), (B @ c**4, Fraction(1, 5)), (B @ (A @ c**3), Fraction(1, 20)),
        (B @ (A @ (A @ (A @ c))), Fraction(1, 120)), (B @ (c**2 * (A @ c)), Fraction(1, 10)),
    ]
    for val, exact in conds5:
        assert abs(val - float(exact)) < 1e-14
    for val, exact in [(B4.sum(), 1), (B4 @ c, 0.5), (B4 @ c**2, 1 / 3), (B4 @ (A @ c), 1 / 6),
                       (B4 @ c**3, 0.25), (B4 @ (A @ (A @ c)), 1 / 24)]:
        assert abs(val - exact) < 1e-14
    assert abs(B4 @ c**4 - 0.2) > 1e-4  # the embedded pair really is of order 4, not 5
    assert np.array_equal(A[6, :6], B[:6]) and B[6] == 0.0
    assert np.allclose(tb.P.sum(axis=1), B, atol=1e-14)


def test_dop853_tableau_order_conditions_and_scipy(monkeypatch: pytest.MonkeyPatch) -> None:
    """DOP853: the coefficients are dop853.f's (as scipy ships them), the 8th-order weights satisfy
    the order conditions of the bushy, tall and root-with-one-subtree trees up to order 8, the
    error weights E5/E3 annihilate c^{q−1} exactly up to q = 5 / 3 (embedded orders), FSAL, and
    the dense output returns y_new at θ = 1."""
    from math import factorial

    from scipy.integrate._ivp import dop853_coefficients as ref

    assert np.array_equal(tb.DOP853_A, ref.A) and np.array_equal(tb.DOP853_C, ref.C)
    assert np.array_equal(tb.DOP853_E5, ref.E5) and np.array_equal(tb.DOP853_E3, ref.E3)
    assert np.array_equal(tb.DOP853_D, ref.D) and np.array_equal(tb.DOP853_B, ref.B)
    A, c, b = tb.DOP853_A[:12, :12], tb.DOP853_C[:12], tb.DOP853_B
    assert np.allclose(tb.DOP853_A.sum(axis=1), tb.DOP853_C, atol=1e-13)
    for q in range(1, 9):  # bushy trees: Σ b c^{q−1} = 1/q
        assert abs(b @ c ** (q - 1) - 1.0 / q) < 1e-13
    v = c.copy()
    for m in range(2, 9):  # tall trees: b A^{m−2} c = 1/m!
        assert abs(b @ v - 1.0 / factorial(m)) < 1e-13
        v = A @ v
    for k in range(0, 6):  # root with k leaves and one child with j leaves: 1/((k+j+2)(j+1))
        for j in range(0, 7 - k):
            assert abs(b @ (c**k * (A @ c**j)) - 1.0 / ((k + j + 2) * (j + 1))) < 1e-12
    c13 = tb.DOP853_C[:13]
    for q in range(1, 9):
        e5, e3 = tb.DOP853_E5 @ c13 ** (q - 1), tb.DOP853_E3 @ c13 ** (q - 1)
        assert (abs(e5) < 1e-15) == (q <= 5), (q, e5)
        assert (abs(e3) < 1e-15) == (q <= 3), (q, e3)
    assert np.array_equal(tb.DOP853.A[12, :12], b) and tb.DOP853.C[11] == tb.DOP853.C[12] == 1.0
    # continuous extension at θ = 1 on y' = λy, one step
    from designkit.simulation.numpy_path import dense_coefficients, dense_states

    lam, h, y0 = -0.7, 0.4, np.array([[1.3]])
    ks = [lam * y0]
    for st in range(1, 13):
        ks.append(lam * (y0 + h * sum(tb.DOP853.A[st, j] * ks[j] for j in range(st))))
    ynew = y0 + h * sum(b[j] * ks[j] for j in range(12))
    assert abs(ynew[0, 0] - 1.3 * math.exp(lam * h)) < 1e-12  # order 8 on one step
    import designkit.simulation.numpy_path as npth

    # the three extra stages evaluate the loop's field: here y' = λy stands in for it
    monkeypatch.setattr(npth, "_rhs", lambda spec, Y, al, nz: lam * Y)
    F = dense_coefficients(None, tb.DOP853, y0, ynew, ks, np.array([h]), np.zeros(1), np.zeros((1, 1)))
    for th in (0.0, 0.3, 0.75, 1.0):
        yt = dense_states(tb.DOP853, y0, F, np.array([th]))[0, 0]
        assert abs(yt - 1.3 * math.exp(lam * h * th)) < 1e-10, th  # order 7 inside the step
    assert dense_states(tb.DOP853, y0, F, np.array([1.0]))[0, 0] == pytest.approx(ynew[0, 0], abs=1e-15)


def test_initial_step_is_hairers_on_a_linear_field(monkeypatch: pytest.MonkeyPatch) -> None:
    """h0 of HNW I, II.4 on y' = λy, y₀ = 2, λ = −3, atol = 1e-6 (rtol 0), worked by hand:
    d₀ = 2e6, d₁ = 6e6, h₀ = 0.01 d₀/d₁ = 1/300, d₂ = λ²|y₀|/sk = 1.8e7,
    h = min(100 h₀, (0.01/1.8e7)^{1/q}) with q = 5 (DOPRI5) or 8 (DOP853)."""
    import types

    import designkit.simulation.numpy_path as npth
    from designkit.simulation.spec import Options

    monkeypatch.setattr(npth, "_rhs", lambda spec, Y, al, nz: -3.0 * Y)
    spec = types.SimpleNamespace(n_controlled=1, p=1)
    for method, q in (("dopri5", 5), ("dop853", 8)):
        opts = Options(t_final=100.0, rtol=0.0, atol=1e-6, h0=None, h_min=1e-12, max_steps=10, box=1e9,
                       target_tol=1.0, eps_tol=1.0, stop_on_target=False, noise_sigma=0.0, bias=np.zeros(1),
                       seed=0, noise_dt=1.0, t_eval=None, method=method)
        h = npth.initial_steps(spec, opts, np.array([[2.0]]), np.ones(1), np.zeros((1, 1)))
        assert h[0] == pytest.approx(min(100.0 / 300.0, (0.01 / 1.8e7) ** (1.0 / q)), rel=1e-12)


def test_auto_method_rule(P, law) -> None:
    """"auto" is DOP853 where the observer error is not stiff for it, DOPRI5 where it is (α = 30)
    and whenever samples or a monitor look between the steps; an unknown method is an error.

    The rule (``engine.choose_method``) is decided before either engine runs: the compiled engine
    states it at the four α (kernels the rest of the module compiles anyway); the variants — a
    monitor, a ``t_eval`` grid, an explicit method, the feedback mode — run on the numpy engine,
    so that this test does not compile a kernel of its own (a monitor kernel is ≈ 35 s of numba
    on a cold cache; the compiled monitor is checked in ``test_monitor_is_the_max_over_the_trajectory``).
    """
    z0, zh0 = _states(P, 2, seed=1)
    for alpha, want in ((0.5, "dop853"), (3.0, "dop853"), (20.0, "dop853"), (30.0, "dopri5")):
        r = simulate_batch(P, law, alpha, z0, zh0, 1.0, stop_on_target=False)
        assert r.options["method"] == want, alpha
        assert r.engine == "compiled"
        assert simulate_batch(P, law, alpha, z0, zh0, 1.0, stop_on_target=False,
                              engine="numpy").options["method"] == want, alpha
    r = simulate_batch(P, law, [0.5, 30.0], z0, zh0, 1.0, stop_on_target=False, engine="numpy")
    assert r.options["method"] == "dopri5"  # the stiffest trajectory of the batch decides
    src = "def monitor(xt, yt, p):\n    return xt * xt\n"
    r = simulate_batch(P, law, 3.0, z0, zh0, 1.0, monitor=(src, []), stop_on_target=False, engine="numpy")
    assert r.options["method"] == "dopri5"
    r = simulate_batch(P, law, 3.0, z0, zh0, 1.0, t_eval=[0.0, 0.5, 1.0], stop_on_target=False,
                       engine="numpy")
    assert r.options["method"] == "dopri5"
    r = simulate_batch(P, law, 30.0, z0, zh0, 1.0, method="dop853", stop_on_target=False, engine="numpy")
    assert r.options["method"] == "dop853"
    fb = simulate_feedback_batch(P, law, z0=z0, t_final=1.0, engine="numpy")
    assert fb.options["method"] == "dop853"
    with pytest.raises(ValueError, match="method"):
        simulate_batch(P, law, 3.0, z0, zh0, 1.0, method="rk4")


# --------------------------------------------------------------------------------------------
# invariants of the loop
# --------------------------------------------------------------------------------------------


def test_identity_10_and_manifold_invariance(P, law) -> None:
    """‖ε‖² decreases as −2α∫ε₁² (identity (10)); z stays on 𝒵 = {z₁ = z₂² + z₃²}."""
    z0, zh0 = _states(P, 12, seed=3)
    alpha = np.linspace(0.5, 30.0, 12)
    # fine grid during the fast initial transient of ε₁ (rate ≈ α), coarser afterwards
    grid = np.unique(np.concatenate([np.linspace(0.0, 0.5, 5001), np.linspace(0.5, 20.0, 3901)]))
    res = simulate_batch(P, law, alpha, z0, zh0, 20.0, t_eval=grid, stop_on_target=False)
    eps = res.samples_zhat - res.samples_z
    e2 = np.sum(eps**2, axis=2)
    # (10) integrated: ‖ε(t)‖² − ‖ε(0)‖² = −2α ∫₀ᵗ ε₁² ds  (Simpson's rule on the dense grid)
    integral = cumulative_simpson(eps[:, :, 0] ** 2, x=grid, axis=1, initial=0.0)
    lhs = e2 - e2[:, :1]
    rhs = -2.0 * alpha[:, None] * integral
    scale = e2[:, :1]
    assert np.max(np.abs(lhs - rhs) / scale) < 1e-5  # quadrature + integration error
    assert np.max(np.diff(np.sqrt(e2), axis=1)) <= 1e-7
    # max_eps is the sup over the trajectory: here ‖ε(0)‖
    assert np.allclose(res.max_eps, np.sqrt(e2[:, 0]), rtol=1e-12)
    rel = res.samples_z[:, :, 0] - res.samples_z[:, :, 1] ** 2 - res.samples_z[:, :, 2] ** 2
    assert np.max(np.abs(rel) / (1 + res.samples_z[:, :, 0])) < 1e-7


def test_state_feedback_path_is_exact(P, law) -> None:
    """ẑ(0) = z(0) ⇒ ε ≡ 0 exactly; simulate_feedback_batch integrates (9) and agrees with (7)."""
    w = np.random.default_rng(4).uniform(-10, 10, (9, 2))
    z0 = z_from_reduced(P, w)
    coupled = simulate_batch(P, law, 3.0, z0, z0, 30.0, stop_on_target=False)
    assert np.all(coupled.max_eps == 0.0)
    assert np.array_equal(coupled.final_z, coupled.final_zhat)
    fb = simulate_feedback_batch(P, law, w, 30.0, stop_on_target=False)
    assert fb.mode == "feedback" and np.all(fb.max_eps == 0.0)
    assert np.max(np.abs(fb.final_z - coupled.final_z)) <= 1e-12
    # independent reference: (9) in (x̃, ỹ) with scipy
    def f9(t, Y):
        x, y = Y
        xb = x
        if xb >= 0:
            u = 1.0
        elif xb <= -2.0:
            u = 0.1
        else:
            g = 1 / (xb + 2) + 1 / xb
            u = 0.1 if g > 700 else 0.1 + 0.9 / (1 + math.exp(g))
        return [u * y + 1, -u * x]

    for k in range(3):
        ref = solve_ivp(f9, (0, 30.0), w[k], method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
        assert np.max(np.abs(fb.final_z[k, 1:] - ref)) <= 1e-6


def test_vectorizable_exp_and_tanh_against_libm(P, law) -> None:
    """The kernel's _vexp/_vtanh (Taylor polynomial + squarings, no libm) against math.exp/tanh."""
    from designkit.simulation.kernel import _module_for
    from designkit.simulation.spec import build_spec

    mod = _module_for(build_spec(P, law, "coupled", None), None)
    xs = np.concatenate([np.linspace(-708.0, 709.0, 4001), np.linspace(-1.0, 1.0, 401)])
    rel = max(abs(mod._vexp(x) / math.exp(x) - 1.0) for x in xs)
    assert rel <= 1e-12, rel
    xt = np.concatenate([np.linspace(-30.0, 30.0, 4001), np.linspace(-1e-3, 1e-3, 101)])
    ab = max(abs(mod._vtanh(x) - math.tanh(x)) for x in xt)
    assert ab <= 2e-14, ab


# --------------------------------------------------------------------------------------------
# events and statuses
# --------------------------------------------------------------------------------------------


def test_events_and_statuses(P, law) -> None:
    z0 = z_from_reduced(P, [[1.0, 2.0]])
    r = simulate_batch(P, law, None, z0, z0 + 1.0, 50.0, K=[-100.0, 2.0, 0.0], box=1e308)
    assert r.status[0] == "non_finite" and 0 < r.t_end[0] < 50
    assert np.all(np.isfinite(r.final_z))  # the last good state is returned
    r = simulate_batch(P, law, None, z0, z0 + 1.0, 50.0, K=[-100.0, 2.0, 0.0], box=100.0)
    assert r.status[0] == "left_box" and np.max(np.abs(r.final_zhat)) > 100.0
    r = simulate_batch(P, law, 3.0, z0, z0 + 1.0, 50.0, max_steps=10)
    assert r.status[0] == "max_steps" and r.n_accepted[0] == 10
    # target neighbourhood: stop there, or continue to the horizon with the first entry time kept
    z0s, zh0s = _states(P, 16, seed=8)
    kw = dict(target_tol=0.3, eps_tol=0.3)
    stop = simulate_batch(P, law, 3.0, z0s, zh0s, 100.0, stop_on_target=True, **kw)
    run = simulate_batch(P, law, 3.0, z0s, zh0s, 100.0, stop_on_target=False, **kw)
    conv = stop.status == "converged"
    assert conv.sum() >= 8
    assert np.array_equal(conv, run.status == "converged")
    assert np.all(stop.status[~conv] == "horizon") and np.all(np.isnan(stop.time_to_target[~conv]))
    assert np.allclose(stop.t_end[conv], stop.time_to_target[conv])
    assert np.allclose(run.time_to_target[conv], stop.time_to_target[conv], rtol=0, atol=1e-12)
    assert np.all(run.t_end == 100.0)
    d = np.hypot(stop.final_zhat[conv, 1], stop.final_zhat[conv, 2] + 1.0)
    e = np.linalg.norm(stop.final_zhat[conv] - stop.final_z[conv], axis=1)
    assert np.all(d <= 0.3 + 1e-15) and np.all(e <= 0.3 + 1e-15)  # the event lands on the boundary
    # initial state already inside: converged at t = 0
    zt = P.z_target[None, :]
    r = simulate_batch(P, law, 3.0, zt, zt, 10.0)
    assert r.status[0] == "converged" and r.time_to_target[0] == 0.0 and r.t_end[0] == 0.0


def test_sign_changes_of_u_are_counted(P) -> None:
    """With a law taking negative values (a = −1), u = 0 is crossed; count matches the samples."""
    law = maillot_law(P, a=-1.0)
    tr = simulate(P, law, 0.5, x0=(3.0, 5.0, math.pi / 4), zhat0=(-7.0, 5.0, 4.0), t_final=40.0,
                  n_points=8001)
    assert tr.n_sign_changes >= 1
    assert tr.n_sign_changes == tr.u_zero_times.size
    assert np.all(np.abs(np.interp(tr.u_zero_times, tr.t, tr.u)) < 0.05)


# --------------------------------------------------------------------------------------------
# noise, monitor, fallback
# --------------------------------------------------------------------------------------------


def test_noise_generator_is_standard_normal_and_reproducible(P, law) -> None:
    g = gauss_noise(123, np.arange(200000) % 97, np.arange(200000) // 97, 0)
    assert stats.kstest(g, "norm").pvalue > 1e-3
    assert abs(g.mean()) < 0.01 and abs(g.std() - 1.0) < 0.01
    z0, zh0 = _states(P, 6, seed=1)
    kw = dict(noise_sigma=0.2, noise_dt=0.05, stop_on_target=False)
    a = simulate_batch(P, law, 3.0, z0, zh0, 10.0, seed=7, **kw)
    b = simulate_batch(P, law, 3.0, z0, zh0, 10.0, seed=7, **kw)
    c = simulate_batch(P, law, 3.0, z0, zh0, 10.0, seed=8, **kw)
    assert np.array_equal(a.final_zhat, b.final_zhat)
    assert np.max(np.abs(a.final_zhat - c.final_zhat)) > 1e-4
    # the compiled kernel draws the same noise sequence as the numpy path
    n = simulate_batch(P, law, 3.0, z0, zh0, 10.0, seed=7, engine="numpy", **kw)
    assert np.max(np.abs(a.final_zhat - n.final_zhat)) < 1e-6
    # a trajectory's noise depends on (seed, its index in the batch) only, not on the other rows
    head = simulate_batch(P, law, 3.0, z0[:3], zh0[:3], 10.0, seed=7, **kw)
    assert np.max(np.abs(head.final_zhat - a.final_zhat[:3])) < 1e-12


def test_monitor_is_the_max_over_the_trajectory(P, law) -> None:
    src = "def monitor(xt, yt, p):\n    return xt * xt + (yt + p[0]) ** 2\n"
    z0, zh0 = _states(P, 5, seed=2)
    grid = np.linspace(0, 30.0, 30001)
    r = simulate_batch(P, law, 3.0, z0, zh0, 30.0, monitor=(src, [1.0]), t_eval=grid, stop_on_target=False)
    V = r.samples_zhat[:, :, 1] ** 2 + (r.samples_zhat[:, :, 2] + 1.0) ** 2
    vmax = V.max(axis=1)
    assert np.all(r.max_monitor >= V[:, 0])  # includes t = 0
    assert np.allclose(r.max_monitor, vmax, rtol=1e-3)
    assert r.max_monitor is not None and r.max_monitor.shape == (5,)
    assert simulate_batch(P, law, 3.0, z0, zh0, 1.0).max_monitor is None


def test_law_without_kernel_uses_numpy_view_with_notice(P) -> None:
    law = smooth_step_law(P)
    bare = dataclasses.replace(law, kernel_source=None)
    z0, zh0 = _states(P, 4, seed=6)
    with pytest.warns(UserWarning, match="numpy view"):
        r = simulate_batch(P, bare, 3.0, z0, zh0, 15.0, stop_on_target=False)
    assert r.engine == "numpy"

    def f(t, Y):
        z1, z2, z3, w1, w2, w3 = Y
        tt = max(0.0, -w2 / 0.3)
        u = 1.0 - 2.0 * tt**3 / (1.0 + tt**3)
        q = w1 - z1
        return [2 * z2, 1 + u * z3, -u * z2, 2 * w2 - 3.0 * q, 1 + u * w3 - 2 * q, -u * w2]

    for k in range(4):
        ref = solve_ivp(f, (0, 15.0), np.concatenate([z0[k], zh0[k]]), method="DOP853", rtol=1e-12,
                        atol=1e-12).y[:, -1]
        assert np.max(np.abs(np.concatenate([r.final_z[k], r.final_zhat[k]]) - ref)) <= 1e-6


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(z0=[[1.0, 2.0, 3.0]]), "z0 is off the invariant manifold"),
        (dict(z0=[[np.nan, 0.0, 0.0]]), "z0 has non-finite"),
        (dict(zhat0=[[np.inf, 0.0, 0.0]]), "zhat0 has non-finite"),
        (dict(t_final=0.0), "t_final"),
        (dict(t_final=-1.0), "t_final"),
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=[1.0, 2.0]), "alpha"),
        (dict(zhat0=np.zeros((2, 3))), "same number of rows"),
        (dict(z0=np.zeros((1, 2))), "z0 must have shape"),
        (dict(rtol=-1.0), "rtol"),
        (dict(monitor=("def f(x): return 0", [])), "monitor"),
        (dict(K=[1.0, 2.0]), "K must have shape"),
        (dict(t_eval=[0.0, 5.0, 200.0]), "t_eval"),
        (dict(noise_sigma=-0.1), "noise_sigma"),
    ],
)
def test_bad_input_names_the_argument(P, law, kwargs, match) -> None:
    base = dict(alpha=3.0, z0=P.z_target[None, :], zhat0=P.z_target[None, :], t_final=10.0)
    base.update(kwargs)
    a = base.pop("alpha")
    with pytest.raises(ValueError, match=match):
        simulate_batch(P, law, a, **base)


def test_simulate_input_checks(P, law) -> None:
    with pytest.raises(ValueError, match="exactly one of x0"):
        simulate(P, law, 3.0, x0=(1, 2, 3), z0=(1, 0, 1), zhat0=(0, 0, 0), t_final=1)
    with pytest.raises(ValueError, match="x0"):
        simulate(P, law, 3.0, x0=(1, np.nan, 3), zhat0=(0, 0, 0), t_final=1)
    with pytest.raises(ValueError, match="u_max"):
        simulate(P, maillot_law(2.0), 3.0, x0=(1, 2, 3), zhat0=(0, 0, 0), t_final=1)


# --------------------------------------------------------------------------------------------
# basin helper, CLI, report
# --------------------------------------------------------------------------------------------


def test_wilson_interval_known_values() -> None:
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and abs(hi - 0.27753) < 1e-4
    lo, hi = wilson_interval(50, 100)
    assert abs(lo - 0.40383) < 1e-4 and abs(hi - 0.59617) < 1e-4


def test_basin_statistics(P, law) -> None:
    st, res = estimate_basin(P, law, 30.0, n=64, t_final=100.0, seed=3, target_tol=0.3, eps_tol=0.3)
    conv = res.status == "converged"
    assert st.n == 64 and st.n_converged == int(conv.sum())
    assert st.fraction == conv.mean()
    assert st.ci95[0] <= st.fraction <= st.ci95[1]
    if conv.any():
        t = res.time_to_target[conv]
        assert st.time_to_target["median"] == pytest.approx(np.median(t))
        assert st.time_to_target["max"] == pytest.approx(t.max())
    assert basin_statistics(res).to_dict() == st.to_dict()
    assert sum(st.counts.values()) == 64


def test_cli_simulate_json(P, law, tmp_path) -> None:
    from typer.testing import CliRunner

    from designkit.cli.main import app

    runner = CliRunner()
    png = tmp_path / "fig.png"
    out = runner.invoke(app, ["simulate", "--alpha", "30", "--x0", "3", "5", str(math.pi / 4), "--zhat0",
                              "-7", "5", "4", "--t-final", "20", "--law", "maillot", "--json",
                              "--plot", str(png)])
    assert out.exit_code == 0, out.output
    data = json.loads(out.stdout)
    for key in ("status", "t_final", "final_z", "final_zhat", "max_eps", "time_to_target"):
        assert key in data
    tr = simulate(P, law, 30.0, x0=(3, 5, math.pi / 4), zhat0=(-7, 5, 4), t_final=20.0)
    assert np.allclose(data["final_z"], tr.final_z, atol=1e-12)
    assert data["time_to_target"] is None and data["status"] == "horizon"
    assert png.stat().st_size > 1000
    bad = runner.invoke(app, ["simulate", "--alpha", "-1", "--law", "maillot"])
    assert bad.exit_code == 2 and "alpha" in bad.output
    bad = runner.invoke(app, ["simulate", "--alpha", "1", "--law", "nonsense"])
    assert bad.exit_code == 2 and "--law" in bad.output
    # --method: the pair is chosen, recorded, and the two agree within the integration accuracy
    m8 = runner.invoke(app, ["simulate", "--alpha", "30", "--x0", "3", "5", str(math.pi / 4), "--zhat0",
                             "-7", "5", "4", "--t-final", "20", "--law", "maillot", "--json",
                             "--method", "dop853"])
    d8 = json.loads(m8.stdout)
    assert data["method"] == "dopri5" and d8["method"] == "dop853"  # auto with samples: DOPRI5
    assert d8["n_accepted"] < data["n_accepted"]
    assert np.allclose(d8["final_z"], data["final_z"], atol=1e-6)
    bad = runner.invoke(app, ["simulate", "--alpha", "1", "--method", "rk4"])
    assert bad.exit_code == 2 and "method" in bad.output
