"""IPOPT synthesis of the smooth bounded family for any planar closed problem (the general path).

For a problem whose target is not the drone's (u* ≠ u_max, or no half-plane Lyapunov identity),
:func:`synthesize_general` optimizes θ of :mod:`designkit.feedback.smooth_bounded` — bounded by
construction, λ(z_F*) = u* for every θ — starting from the LQR gain mapped into the family
(:func:`~designkit.feedback.smooth_bounded.lqr_start`).  The NLP is direct multiple shooting as
for the drone (:mod:`designkit.feedback.synthesis`): training states ξ⁽ⁱ⁾ uniform in
[−w, w]² in the normalized coordinates ξ = (z_F − z_F*)/ℓ, the loop (9) integrated by RK4 with
step h on [0, T_h] in shooting intervals of K steps, node states as variables with continuity
constraints, and the cost rewarding convergence

    J(θ) = (1/n) Σᵢ ∫₀^{T_h} (t/T_h) √(‖ξ‖² + δ²) dt / T_h.

T_h is set from the start's linearization: T_h = ``horizon``/σ₀ with σ₀ = −max Re λ(J₀) the decay
rate of the starting law's Jacobian (``horizon`` = 8 by default), or T_h = 4 ``horizon`` r
(r = :func:`~designkit.feedback.smooth_bounded.problem_length`: the problem's r, or
1/max(|u_min|, |u_max|)) when J₀ is not Hurwitz.  θ is boxed,
|θᵢ| ≤ max(4, 1.5‖θ₀‖∞): the training reshapes the start but does not scale its gains much
(higher gains saturate sooner, which shrinks the certified region — on the rotor a box of 13
instead of 6.6 lowers J by 2 % and the certified area by a factor 5 — and stiffens the loop
beyond RK4's stability region); the step h = T_h/(n_int K) is checked afterwards against h/4.

**Centre case** (u* at an input bound and J = A + u*B a centre, e.g. the rotor with u* = u_min):
every law of the family has ∇λ(z_F*) = 0, so the linearization decides nothing and stability of
z_F* is decided at third order by the weak-focus coefficient c₄(θ)
(:func:`~designkit.feedback.smooth_bounded.bound_weak_focus_c4`, a polynomial of degree 4 in θ):
c₄ < 0 is an asymptotically stable weak focus, c₄ > 0 an unstable one.  The convergence cost
alone does not see the sign of c₄ — on the rotor with u ∈ [0, 2] the unconstrained optimum has
c₄ = +629: the target repels and trajectories settle on a small limit cycle, which the cost,
integrated over a finite horizon, rewards about as much as convergence — so the NLP carries the
constraint c₄(θ) ≤ :func:`~designkit.feedback.smooth_bounded.centre_c4_bound` (c₄ℓ²/Δ ≤ −8), and
the start (:func:`~designkit.feedback.smooth_bounded.lqr_start`) satisfies it with room.

The result is honest: ``failed`` keeps the start (with the reason) when IPOPT fails, when the cost
does not decrease, or when the trained law loses the local exponential stability that the start
had (exact Jacobian test of :func:`designkit.feedback.linearization.local_stability`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from designkit.feedback.ipopt import NlpOutcome, solve_training_nlp
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.linearization import local_stability
from designkit.feedback.smooth_bounded import (
    bound_weak_focus_c4,
    centre_c4_bound,
    family_mode,
    lqr_start,
    power_of_two_scale,
    problem_length,
    smooth_bounded_casadi,
    smooth_bounded_law,
    theta_names,
)
from designkit.feedback.subsystem import FeedbackSubsystem, feedback_subsystem
from designkit.systems import Problem

__all__ = ["synthesize_general", "general_training_states"]


def _poly_casadi(poly: sp.Expr, symbols: tuple[sp.Symbol, ...], theta: Any) -> Any:
    """The polynomial ``poly`` in ``symbols`` as a CasADi expression of ``theta`` (term by term)."""
    P = sp.Poly(poly, *symbols)
    out = 0
    for mono, coef in P.terms():
        term = float(coef)
        for i, e in enumerate(mono):
            if e:
                term = term * theta[i] ** int(e)
        out = out + term
    return out


def general_training_states(n: int, seed: int = 1, half_width: float = 2.0) -> np.ndarray:
    """n normalized training states ξ uniform in [−w, w]² (numpy ``default_rng(seed)``).

    Parameters
    ----------
    n : int
        Number of states.
    seed : int
        Seed.
    half_width : float
        w, in units of the law's length scale ℓ.

    Returns
    -------
    ndarray
        Shape (n, 2).
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n_train must be a positive integer; got {n!r}")
    if not (math.isfinite(half_width) and half_width > 0):
        raise ValueError(f"half_width must be a positive finite number; got {half_width!r}")
    return np.random.default_rng(seed).uniform(-half_width, half_width, size=(int(n), 2))


def _rk4(law: FeedbackLaw, fs: FeedbackSubsystem, S0: np.ndarray, h: float, n_steps: int) -> np.ndarray:
    """RK4 of (9) under ``law`` for the rows of S0 (unnormalized); states at every step."""
    out = np.empty((n_steps + 1,) + S0.shape)
    out[0] = S0
    x, y = S0[:, 0].copy(), S0[:, 1].copy()

    def f(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The planar field (9) under the law."""
        return fs.field(x, y, law(x, y))

    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n_steps):
            k1 = f(x, y)
            k2 = f(x + h / 2 * k1[0], y + h / 2 * k1[1])
            k3 = f(x + h / 2 * k2[0], y + h / 2 * k2[1])
            k4 = f(x + h * k3[0], y + h * k3[1])
            x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            y = y + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            out[k + 1, :, 0], out[k + 1, :, 1] = x, y
    return out


def synthesize_general(
    problem: Problem,
    *,
    n_train: int = 24,
    horizon: float = 8.0,
    n_steps: int = 200,
    steps_per_interval: int = 10,
    delta: float = 0.02,
    seed: int = 1,
    half_width: float = 2.0,
    theta_start: Any = None,
    max_iter: int = 60,
    theta_bound: float | None = None,
    on_iteration: Callable[[int, float], None] | None = None,
) -> dict[str, Any]:
    """Optimize θ of the smooth bounded family for ``problem`` with IPOPT (module docstring).

    Parameters
    ----------
    problem : Problem
        A problem whose feedback subsystem (9) is planar and closed.
    n_train : int
        Number of training states.
    horizon : float
        T_h in units of the start's time constant 1/σ₀ (module docstring).
    n_steps : int
        RK4 steps on [0, T_h] (rounded to a multiple of ``steps_per_interval``).
    steps_per_interval : int
        K, RK4 steps per shooting interval.
    delta : float
        Smoothing δ of the distance in the cost.
    seed : int
        Seed of the training states.
    half_width : float
        Training states in [−w, w]² in units of ℓ.
    theta_start : sequence of float or None
        θ₀ (default: :func:`~designkit.feedback.smooth_bounded.lqr_start`).
    max_iter : int
        IPOPT's iteration limit.
    theta_bound : float or None
        The box |θᵢ| ≤ bound (default max(4, 1.5‖θ₀‖∞)).
    on_iteration : callable (k, J) or None
        Progress callback.

    Returns
    -------
    dict
        ``law``, ``status`` ("optimal", "acceptable", "max_iter", "failed"), ``message``,
        ``theta``, ``theta_start``, ``theta_names``, ``cost_start``, ``cost``, ``iterations``,
        ``solve_time_s``, ``training``, ``start`` (the LQR record), ``local`` (the trained law's
        exact Jacobian test).

    Raises
    ------
    ValueError
        If the problem is not planar and closed or an option is out of range.
    """
    fs = feedback_subsystem(problem)
    for nm, v in (("horizon", horizon), ("delta", delta), ("half_width", half_width)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{nm} must be a positive finite number; got {v!r}")
    for nm, v, lo in (("n_steps", n_steps, 1), ("steps_per_interval", steps_per_interval, 1),
                      ("max_iter", max_iter, 0)):
        if isinstance(v, bool) or int(v) != v or v < lo:
            raise ValueError(f"{nm} must be an integer ≥ {lo}; got {v!r}")
    t_start = time.perf_counter()
    sysm = problem.system
    lo, um, us = sysm.u_min, sysm.u_max, problem.u_target
    mode = family_mode(lo, um, us)
    names = theta_names(mode)
    ell = power_of_two_scale(problem_length(problem))
    th0_lqr, start = lqr_start(problem, scale=ell)
    if theta_start is None:
        th0 = th0_lqr
    else:
        th0 = tuple(float(v) for v in np.asarray(theta_start, dtype=float).ravel())
        if len(th0) != len(names) or not all(math.isfinite(v) for v in th0):
            raise ValueError(f"theta_start must be {len(names)} finite numbers {names}; got {theta_start!r}")
        start = start | {"method": "given", "message": "θ₀ given by the caller"}
    law0 = smooth_bounded_law(problem, th0, scale=ell)
    loc0 = local_stability(problem, law0)
    sigma0 = -float(loc0["max_real_part"]) if loc0.get("J") is not None else -math.inf
    T_h = horizon / sigma0 if loc0["exponential"] and sigma0 > 0 else 4.0 * horizon * problem_length(problem)
    K = int(steps_per_interval)
    n_int = max(1, int(round(n_steps / K)))
    h = T_h / (n_int * K)
    xi = general_training_states(n_train, seed=seed, half_width=half_width)
    n = xi.shape[0]
    tx, ty = (float(v) for v in fs.target)
    bound = max(4.0, 1.5 * max(abs(v) for v in th0)) if theta_bound is None else float(theta_bound)
    if not (math.isfinite(bound) and bound > max(abs(v) for v in th0)):
        raise ValueError(f"theta_bound must be a finite number above ‖θ₀‖∞ = {max(abs(v) for v in th0):.6g}; "
                         f"got {theta_bound!r}")
    xs = ca.SX.sym("x", 3)
    ts = ca.SX.sym("t0")
    th = ca.SX.sym("theta", len(names))
    A, B, b, bu = ca.DM(fs.A), ca.DM(fs.B), ca.DM(fs.b), ca.DM(fs.b_u)
    zt = ca.DM([tx, ty])

    def f(x: Any, t: Any) -> Any:
        """The normalized field ξ̇ of (9) and the running cost at ``x`` = (ξ, J), time ``t``."""
        p = zt + ell * x[:2]
        u = smooth_bounded_casadi(x[0], x[1], th, lo, um, us)
        dp = ca.mtimes(A, p) + u * (ca.mtimes(B, p) + bu) + b
        dist = ca.sqrt(x[0] ** 2 + x[1] ** 2 + delta**2)
        return ca.vertcat(dp / ell, (t / T_h) * dist / T_h)

    x, t = xs, ts
    for _ in range(K):
        k1 = f(x, t)
        k2 = f(x + h / 2 * k1, t + h / 2)
        k3 = f(x + h / 2 * k2, t + h / 2)
        k4 = f(x + h * k3, t + h)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = t + h
    interval = ca.Function("interval", [xs, ts, th], [x])
    n_nodes = n * n_int
    mapped = interval.map(n_nodes)
    opti = ca.Opti()
    theta = opti.variable(len(names))
    W = opti.variable(2, n * (n_int + 1))
    idx_start = np.array([i * (n_int + 1) + j for i in range(n) for j in range(n_int)])
    t0s = np.tile(np.arange(n_int) * K * h, n)
    out = mapped(ca.vertcat(W[:, idx_start.tolist()], ca.DM.zeros(1, n_nodes)), ca.DM(t0s).T,
                 ca.repmat(theta, 1, n_nodes))
    opti.subject_to(out[:2, :] == W[:, (idx_start + 1).tolist()])
    opti.subject_to(W[:, (np.arange(n) * (n_int + 1)).tolist()] == ca.DM(xi.T))
    J = ca.sum2(out[2, :]) / n
    opti.minimize(J)
    opti.subject_to(opti.bounded(-bound, theta, bound))
    wf = bound_weak_focus_c4(problem, scale=ell) if mode != "interior" else {"applies": False}
    c4_bound = centre_c4_bound(problem, ell) if wf["applies"] else None
    if wf["applies"]:  # the centre case: keep the weak focus stable (module docstring)
        opti.subject_to(_poly_casadi(wf["c4"], wf["symbols"], theta) <= c4_bound)
    traj = _rk4(law0, fs, np.array([tx, ty]) + ell * xi, h, n_int * K)
    W0 = ((traj[::K].transpose(1, 0, 2).reshape(-1, 2)) - [tx, ty]) / ell
    finite0 = bool(np.all(np.isfinite(W0)))
    if finite0:
        opti.set_initial(W, W0.T)
    opti.set_initial(theta, ca.DM(th0))
    cost_fn = ca.Function("J", [theta, W], [J])
    cost_start = float(cost_fn(ca.DM(th0), ca.DM(W0.T))) if finite0 else math.inf
    training = {"n_train": n, "seed": seed, "half_width_scale": half_width, "scale": ell, "horizon": T_h,
                "step": h, "steps_per_interval": K, "n_intervals": n_int, "delta": delta,
                "theta_bound": bound, "c4_bound": c4_bound,
                "cost": "mean over training states of ∫ (t/T_h) sqrt(‖ξ‖²+δ²) dt / T_h, ξ = (z_F − z_F*)/ℓ"}

    def remeasure(th: tuple[float, ...]) -> float:
        """J(θ) on a consistent trajectory of the law θ (inf where it is not finite)."""
        tr = _rk4(smooth_bounded_law(problem, th, scale=ell), fs, np.array([tx, ty]) + ell * xi, h, n_int * K)
        Wt = (tr[::K].transpose(1, 0, 2).reshape(-1, 2) - [tx, ty]) / ell
        return float(cost_fn(ca.DM(th), ca.DM(Wt.T))) if np.all(np.isfinite(Wt)) else math.inf

    if max_iter == 0:
        nlp = NlpOutcome("failed", "max_iter = 0: the start, untrained", th0, cost_start, 0)
    else:
        nlp = solve_training_nlp(opti, theta, J, theta_start=th0, cost_start=cost_start, max_iter=max_iter,
                                 remeasure=remeasure, on_iteration=on_iteration)
    status, message, theta_opt, cost, iters = nlp.status, nlp.message, nlp.theta, nlp.cost, nlp.iterations
    history = nlp.history
    if status != "failed" and wf["applies"]:
        at = dict(zip(wf["symbols"], [sp.Rational(v) for v in theta_opt], strict=True))
        c4_opt = float(wf["c4"].subs(at))
        training["c4"] = c4_opt
        if not c4_opt < 0:
            message += (f"; the trained law's weak-focus coefficient c₄ = {c4_opt:.4g} is not negative, "
                        "keeping θ₀")
            status, theta_opt, cost = "failed", th0, cost_start
    law = smooth_bounded_law(problem, theta_opt, scale=ell, trained_on=training)
    loc = local_stability(problem, law)
    if status != "failed" and loc0["exponential"] and not loc["exponential"]:
        message += f"; the trained law loses local exponential stability ({loc['message']}), keeping θ₀"
        status, theta_opt, cost = "failed", th0, cost_start
        law = smooth_bounded_law(problem, th0, scale=ell, trained_on=training)
        loc = loc0
    coarse = _rk4(law, fs, np.array([tx, ty]) + ell * xi, h, n_int * K)[-1]
    fine = _rk4(law, fs, np.array([tx, ty]) + ell * xi, h / 4, 4 * n_int * K)[-1]
    rk4_dev = float(np.max(np.hypot(*(coarse - fine).T)) / ell) if np.all(np.isfinite(fine)) else math.inf
    if not rk4_dev <= 0.05:
        message += (f"; warning: the NLP's RK4 step is too coarse for this law (end states move by "
                    f"{rk4_dev:.3g} ℓ with h/4)")
    return {"law": law, "status": status, "message": message.lstrip("; "), "theta": theta_opt,
            "theta_start": th0, "theta_names": names, "cost_start": cost_start, "cost": cost,
            "iterations": iters, "solve_time_s": time.perf_counter() - t_start,
            "training": training | {"history": history, "rk4_max_end_deviation_scale": rk4_dev},
            "start": start, "local": loc}
