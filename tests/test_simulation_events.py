"""time_to_target is the crossing time into the target neighbourhood, not the end of a step.

Independent reference: scipy's DOP853 at rtol = atol = 1e-12 on the loop (7) written here from
the paper's equations (A, B, b, C of (5), K' = (α, 2, 0)), with a terminal ``events`` function
g(t, Y) = max(‖(ẑ₂, ẑ₃) − (0, −r)‖ − tol_z, ‖ẑ − z‖ − tol_ε) (the event is: both below).  Two
laws in closed form: the paper's C∞ law of [18] and designkit's smooth step u = u_max(1 − 2s),
s = tᵏ/(1 + tᵏ), t = max(0, −x̄/(w r)), k = 3, w = 0.3; x̄ = ẑ₂, u_max = r = 1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from designkit.feedback import maillot_law, smooth_step_law
from designkit.problems import drone
from designkit.simulation import sample_initial_states, simulate_batch, simulate_feedback_batch


def u_paper(xb: float) -> float:
    """C∞ law of [18]: a + (u_max − a)/(1 + exp(1/(x̄ + ε) + 1/x̄)) on −ε < x̄ < 0; a = 0.1, ε = 2."""
    if xb >= 0.0:
        return 1.0
    if xb <= -2.0:
        return 0.1
    g = 1.0 / (xb + 2.0) + 1.0 / xb
    return 0.1 if g > 700.0 else 0.1 + 0.9 / (1.0 + math.exp(g))


def u_smooth_step(xb: float) -> float:
    t = max(0.0, -xb / 0.3)
    return 1.0 - 2.0 * t**3 / (1.0 + t**3)


LAWS = {"paper": (maillot_law, u_paper), "smooth_step": (smooth_step_law, u_smooth_step)}
TOL_Z, TOL_EPS = 0.2, 0.1


def reference_crossing(u, z0, zh0, alpha, T):
    """First time where both ‖(ẑ₂, ẑ₃) − (0, −1)‖ ≤ TOL_Z and ‖ε‖ ≤ TOL_EPS (NaN if never)."""

    def f(t, Y):
        z1, z2, z3, w1, w2, w3 = Y
        uu = u(w2)
        q = w1 - z1
        return [2 * z2, 1 + uu * z3, -uu * z2, 2 * w2 - alpha * q, 1 + uu * w3 - 2 * q, -uu * w2]

    def g(t, Y):
        d = math.hypot(Y[4], Y[5] + 1.0)
        e = math.sqrt((Y[3] - Y[0]) ** 2 + (Y[4] - Y[1]) ** 2 + (Y[5] - Y[2]) ** 2)
        return max(d - TOL_Z, e - TOL_EPS)

    g.terminal = True
    g.direction = -1
    sol = solve_ivp(f, (0.0, T), np.concatenate([z0, zh0]), method="DOP853", rtol=1e-12, atol=1e-12,
                    events=g)
    assert sol.success
    te = sol.t_events[0]
    return (float(te[0]), sol.y_events[0][0]) if te.size else (math.nan, None)


# the smooth step runs on the numpy path only: its compiled kernel would add ~10 s of numba
# compile to a cold test run, and the numpy path implements the same event location
@pytest.mark.parametrize(
    "lawname,alpha,engine",
    [("paper", 3.0, "compiled"), ("paper", 0.5, "compiled"), ("paper", 3.0, "numpy"),
     ("smooth_step", 3.0, "numpy")],
)
def test_time_to_target_is_the_crossing_time(lawname: str, alpha: float, engine: str) -> None:
    P = drone(1.0)
    make, u = LAWS[lawname]
    law = make(P)
    z0, zh0 = sample_initial_states(P, 6, half_width=6.0, sigma=2.0, seed=41)
    T = 60.0
    ref = [reference_crossing(u, z0[k], zh0[k], alpha, T) for k in range(len(z0))]
    t_ref = np.array([r[0] for r in ref])
    assert np.isfinite(t_ref).sum() >= 3  # the comparison is not vacuous
    kw = dict(target_tol=TOL_Z, eps_tol=TOL_EPS, rtol=1e-11, atol=1e-11, engine=engine)
    stop = simulate_batch(P, law, alpha, z0, zh0, T, stop_on_target=True, **kw)
    run = simulate_batch(P, law, alpha, z0, zh0, T, stop_on_target=False, **kw)
    assert np.array_equal(np.isnan(stop.time_to_target), np.isnan(t_ref))
    hit = np.isfinite(t_ref)
    dt = np.abs(stop.time_to_target[hit] - t_ref[hit])
    assert dt.max() <= 1e-6, f"crossing times differ by up to {dt.max():.2e}"
    # a step is ~1e-2..1e-1 long: one step late would fail by orders of magnitude
    assert np.median(stop.n_accepted[hit]) > 0
    # running on to the horizon records the same crossing time
    assert np.max(np.abs(run.time_to_target[hit] - t_ref[hit])) <= 1e-6
    # with stop_on_target the trajectory ends at the crossing, in the state there
    assert np.array_equal(stop.t_end[hit], stop.time_to_target[hit])
    yref = np.array([ref[k][1] for k in np.nonzero(hit)[0]])
    got = np.hstack([stop.final_z[hit], stop.final_zhat[hit]])
    assert np.max(np.abs(got - yref)) <= 1e-6


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_default_tolerances_locate_within_integration_accuracy(engine: str) -> None:
    """With the default tolerances the crossing is still found within the step, to ≲ 1e-5."""
    P = drone(1.0)
    law = maillot_law(P)
    z0, zh0 = sample_initial_states(P, 4, half_width=6.0, sigma=2.0, seed=7)
    T = 60.0
    t_ref = np.array([reference_crossing(u_paper, z0[k], zh0[k], 3.0, T)[0] for k in range(4)])
    res = simulate_batch(P, law, 3.0, z0, zh0, T, target_tol=TOL_Z, eps_tol=TOL_EPS, engine=engine)
    hit = np.isfinite(t_ref)
    assert hit.sum() >= 2
    assert np.max(np.abs(res.time_to_target[hit] - t_ref[hit])) <= 1e-5


# DOPRI5: the two engines run the same arithmetic up to FMA contraction and take the same steps,
# so they agree to round-off.  DOP853: its error estimate is O(h⁸) and, where the step grows
# back out of a small one (growth-limited steps after a sharp turn of the law), passes through the
# level of the rounding of the stages (≈ 1e-15 absolute against atol = 5e-9), so FMA contraction
# can part the engines' steps; both stay within the integration accuracy (≤ 1e-5 on crossing
# times, as against the reference; measured 1.2e-8 here, 1.2e-7 on final states at T = 100).
AGREE = {"dopri5": (1e-10, 1e-9), "dop853": (1e-5, 1e-5)}


@pytest.mark.parametrize("method", ["dopri5", "dop853"])
def test_engines_agree_on_located_events_with_samples_and_feedback_mode(method: str) -> None:
    """Both engines locate the same crossing; samples stop at it; loop (9) stops on the boundary."""
    P = drone(1.0)
    law = maillot_law(P)
    z0, zh0 = sample_initial_states(P, 6, half_width=6.0, sigma=2.0, seed=41)
    grid = np.linspace(0.0, 60.0, 121)
    kw = dict(target_tol=TOL_Z, t_eval=grid, method=method)
    tol_t, tol_y = AGREE[method]
    rc, rn = (simulate_batch(P, law, 3.0, z0, zh0, 60.0, eps_tol=TOL_EPS, engine=e, **kw)
              for e in ("compiled", "numpy"))
    assert rc.options["method"] == rn.options["method"] == method
    hit = np.isfinite(rc.time_to_target)
    assert hit.sum() >= 3
    assert np.max(np.abs(rc.time_to_target[hit] - rn.time_to_target[hit])) <= tol_t
    assert np.max(np.abs(rc.final_zhat - rn.final_zhat)) <= tol_y
    assert np.array_equal(np.isnan(rc.samples_z), np.isnan(rn.samples_z))
    for k in np.nonzero(hit)[0]:
        last = np.nonzero(np.isfinite(rc.samples_z[k, :, 0]))[0].max()
        assert grid[last] <= rc.time_to_target[k]
        assert last + 1 == grid.size or grid[last + 1] > rc.time_to_target[k]
    # the state-feedback loop (9): ε ≡ 0, the event is the distance alone, reached on the boundary
    fc, fn = (simulate_feedback_batch(P, law, z0=z0, t_final=60.0, engine=e, **kw)
              for e in ("compiled", "numpy"))
    fh = np.isfinite(fc.time_to_target)
    assert fh.sum() >= 3 and np.array_equal(fh, np.isfinite(fn.time_to_target))
    assert np.max(np.abs(fc.time_to_target[fh] - fn.time_to_target[fh])) <= tol_t
    d = np.hypot(fc.final_z[fh, 1], fc.final_z[fh, 2] + 1.0)
    assert np.all(d <= TOL_Z + 1e-15) and np.all(d >= TOL_Z - 1e-9)  # 1e-15: hypot vs the kernel's sqrt
