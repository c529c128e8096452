"""``synthesize``: optimize a structured C² law with CasADi + IPOPT over a training set.

The law is the structure-preserving rational family of :mod:`designkit.feedback.structured`,

    u = u_max (1 − 2 s),  s = T/(1 + T),  T = m³ N/D,  m = max(0, −x̄/r),

bounded by construction (−u_max < u ≤ u_max), equal to u_max on {x̄ ≥ 0} and hence at the target,
C² for every parameter θ, and GAS for every θ by the structural Lyapunov/LaSalle argument of
:mod:`designkit.feedback.gas` (V = x̄² + ȳ², V̇ = 2x̄(1 − r u) = 4x̄ s ≤ 0) — so the optimizer only
shapes the transient, it cannot break stability.

The NLP (direct multiple shooting): for training states ξ⁽ⁱ⁾, i = 1…n, the loop (9) is integrated
by RK4 with step h on [0, T_h], grouped in shooting intervals of K steps with node states as
variables and continuity constraints; the cost is the time-weighted distance

    J(θ) = (1/n) Σᵢ ∫₀^{T_h} (t/T_h) √(x̄² + ȳ² + δ² r²) dt / (r T_h)

(accumulated by the same RK4 steps).  Note (guidance (a) of the design notes): at the target u
attains its maximum, ∇u = 0 there, and the linearization of (9) at (0, −r) is the rotation with
eigenvalues ±i u_max for every smooth law; the decay near the target is algebraic, never
exponential, and the cost above rewards making it fast down to the 0.05 r neighbourhood.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from designkit.feedback.gas import half_plane_gas_certificate, lyapunov_identity
from designkit.feedback.general_synthesis import synthesize_general
from designkit.feedback.ipopt import solve_training_nlp
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.structured import (
    THETA_DIM,
    THETA_NAMES,
    THETA_START,
    structured_casadi,
    structured_law,
)
from designkit.feedback.subsystem import feedback_subsystem
from designkit.systems import Problem

__all__ = ["SynthesisResult", "synthesize", "training_states", "THETA_BOUNDS", "has_half_plane_structure"]

#: box constraints on θ inside the NLP (exponents and linear coefficients of N and D)
THETA_BOUNDS: dict[str, tuple[float, float]] = {
    "a0": (-6.0, 8.0), "a1": (-10.0, 10.0), "a2": (-10.0, 10.0), "a3": (-10.0, 10.0),
    "b0": (-10.0, 2.0), "b1": (-6.0, 6.0), "b2": (-6.0, 6.0), "b3": (-10.0, 10.0),
    "b4": (-10.0, 10.0), "b5": (-10.0, 10.0),
}


@dataclass
class SynthesisResult:
    """Outcome of :func:`synthesize`.

    ``law`` is the optimized law (or the starting law when the solve failed, see ``status``);
    ``status`` ∈ {"optimal", "acceptable", "max_iter", "failed"}; ``cost_start``/``cost`` are
    J(θ₀) and J(θ*) under the NLP's own RK4 discretization; ``certificate`` is the structural GAS
    certificate stored on the law (the drone's path).  ``path`` is ``"structured"`` (the drone's
    half-plane family) or ``"general"`` (the smooth bounded family of
    :mod:`designkit.feedback.smooth_bounded`); the general path also records ``theta_names``,
    ``start`` (the LQR start and why it is or is not one) and ``local`` (the exact Jacobian test).
    """

    law: FeedbackLaw
    status: str
    message: str
    theta: tuple[float, ...]
    theta_start: tuple[float, ...]
    cost_start: float
    cost: float
    iterations: int
    solve_time_s: float
    training: dict[str, Any] = field(default_factory=dict)
    path: str = "structured"
    theta_names: tuple[str, ...] = THETA_NAMES
    start: dict[str, Any] | None = None
    local: dict[str, Any] | None = None

    @property
    def ok(self) -> bool:
        """Whether the solve succeeded (or stopped at its iteration limit) and did not raise the cost."""
        return self.status in ("optimal", "acceptable", "max_iter") and self.cost <= self.cost_start

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form; ``path``, ``start``, ``local`` only on the general path."""
        out = {"status": self.status, "message": self.message,
               "theta": dict(zip(self.theta_names, self.theta, strict=True)),
               "theta_start": list(self.theta_start), "cost_start": self.cost_start, "cost": self.cost,
               "iterations": self.iterations, "solve_time_s": self.solve_time_s,
               "training": self.training, "law": self.law.to_dict()}
        if self.path != "structured":
            out |= {"path": self.path, "start": self.start, "local": self.local}
        return out


def training_states(problem: Problem, n: int, seed: int = 1, half_width: float = 10.0) -> np.ndarray:
    """n initial states (x̃, ỹ) uniform in [−w r, w r]² (numpy ``default_rng(seed)``).

    Parameters
    ----------
    problem : Problem
        The problem (r = 1/u_max scales the square).
    n : int
        Number of states.
    seed : int
        Seed of ``default_rng``.
    half_width : float
        w, in units of r.

    Returns
    -------
    ndarray
        Shape (n, 2).
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n_train must be a positive integer; got {n!r}")
    r = problem.r
    return np.random.default_rng(seed).uniform(-half_width * r, half_width * r, size=(int(n), 2))


def _rk4_numpy(law: FeedbackLaw, fs: Any, S0: np.ndarray, h: float, n_steps: int) -> np.ndarray:
    """RK4 of (9) for all rows of S0; returns the states at every step, shape (n_steps+1, n, 2)."""
    out = np.empty((n_steps + 1,) + S0.shape)
    out[0] = S0
    x, y = S0[:, 0].copy(), S0[:, 1].copy()

    def f(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The planar field (9) at (x̃, ỹ) = (``x``, ``y``) under the law."""
        return fs.field(x, y, law(x, y))

    for k in range(n_steps):
        k1 = f(x, y)
        k2 = f(x + h / 2 * k1[0], y + h / 2 * k1[1])
        k3 = f(x + h / 2 * k2[0], y + h / 2 * k2[1])
        k4 = f(x + h * k3[0], y + h * k3[1])
        x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        y = y + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        out[k + 1, :, 0], out[k + 1, :, 1] = x, y
    return out


def has_half_plane_structure(problem: Problem) -> bool:
    """Whether ``problem`` has the drone's structure: u* = u_max and V̇ ≡ κ x̄ (u_max − u) along (9).

    Parameters
    ----------
    problem : Problem
        A problem with a planar closed feedback subsystem.

    Returns
    -------
    bool
        True when the structured family (GAS for every θ) applies.
    """
    return math.isclose(problem.u_target, problem.u_max) and bool(lyapunov_identity(problem)["ok"])


def synthesize(
    problem: Problem,
    *,
    n_train: int = 24,
    horizon: float | None = None,
    step: float = 0.05,
    steps_per_interval: int = 10,
    delta: float = 0.02,
    seed: int = 1,
    theta_start: Any = None,
    max_iter: int = 60,
    on_iteration: Callable[[int, float], None] | None = None,
) -> SynthesisResult:
    """Optimize θ of a bounded law for ``problem`` with IPOPT (module docstring).

    Two paths.  When the problem has the drone's structure (:func:`has_half_plane_structure`:
    u* = u_max and the Lyapunov identity of :func:`lyapunov_identity`) the structured C² family
    is trained as described above (unchanged from the drone's synthesis).  Otherwise the smooth
    bounded family of :mod:`designkit.feedback.smooth_bounded` is trained from its LQR start by
    :func:`designkit.feedback.general_synthesis.synthesize_general` (``horizon`` then in units
    of the start's time constant, default 8; ``step`` unused, 200 RK4 steps on the horizon).

    On the drone's path ``horizon`` and ``step`` are in units of r (T_h = horizon·r, default 30;
    h = step·r); the NLP has n_train·(T_h/(K h) + 1) node states plus θ.  ``on_iteration(k, J)``
    is called after every IPOPT iteration (progress display).  Never raises on a solver failure:
    the result carries ``status`` "failed" and the starting law.

    Parameters
    ----------
    problem : Problem
        The problem; its feedback subsystem (9) must be planar and closed.
    n_train : int
        Number of training states.
    horizon : float or None
        Horizon of each training trajectory (drone's path: units of r, default 30; general path:
        units of the start's time constant, default 8).
    step : float
        RK4 step, in units of r (drone's path).
    steps_per_interval : int
        K, RK4 steps per multiple-shooting interval.
    delta : float
        Smoothing δ of the distance in the cost.
    seed : int
        Seed of the training states.
    theta_start : sequence of float or None
        θ₀, the starting point (default ``THETA_START`` on the drone's path, the LQR start on
        the general path).
    max_iter : int
        IPOPT's iteration limit.
    on_iteration : callable (k, J) or None
        Progress callback.

    Returns
    -------
    SynthesisResult

    Raises
    ------
    ValueError
        If the feedback coordinates are not a closed planar subsystem or an option is out of
        range (a solver failure is a ``failed`` status, not an exception).
    """
    fs = feedback_subsystem(problem)
    if not has_half_plane_structure(problem):
        res = synthesize_general(problem, n_train=n_train, horizon=8.0 if horizon is None else horizon,
                                 steps_per_interval=steps_per_interval, delta=delta, seed=seed,
                                 theta_start=theta_start, max_iter=max_iter, on_iteration=on_iteration)
        return SynthesisResult(law=res["law"], status=res["status"], message=res["message"],
                               theta=tuple(res["theta"]), theta_start=tuple(res["theta_start"]),
                               cost_start=res["cost_start"], cost=res["cost"], iterations=res["iterations"],
                               solve_time_s=res["solve_time_s"], training=res["training"], path="general",
                               theta_names=tuple(res["theta_names"]), start=res["start"], local=res["local"])
    horizon = 30.0 if horizon is None else horizon
    theta_start = THETA_START if theta_start is None else theta_start
    for nm, v in (("horizon", horizon), ("step", step), ("delta", delta)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{nm} must be a positive finite number; got {v!r}")
    if int(steps_per_interval) != steps_per_interval or steps_per_interval < 1:
        raise ValueError(f"steps_per_interval must be a positive integer; got {steps_per_interval!r}")
    if int(max_iter) != max_iter or max_iter < 0:
        raise ValueError(f"max_iter must be a non-negative integer; got {max_iter!r}")
    th0 = tuple(float(v) for v in np.asarray(theta_start, dtype=float).ravel())
    if len(th0) != THETA_DIM or not all(math.isfinite(v) for v in th0):
        raise ValueError(f"theta_start must be {THETA_DIM} finite numbers {THETA_NAMES}; got {theta_start!r}")
    r, um = fs.r, fs.u_max
    h = step * r
    K = int(steps_per_interval)
    n_int = max(1, int(round(horizon / (step * K))))
    T_h = n_int * K * h
    xi = training_states(problem, n_train, seed=seed)
    n = xi.shape[0]
    t_start = time.perf_counter()
    tx, ty = (float(v) for v in fs.target)
    center = (tx, ty)
    law0 = structured_law(um, th0, center=center)
    # -- the interval map: K RK4 steps of (9) with the running cost as a third state ----------
    xs = ca.SX.sym("x", 3)
    ts = ca.SX.sym("t0")
    th = ca.SX.sym("theta", THETA_DIM)
    A, B, b, bu = ca.DM(fs.A), ca.DM(fs.B), ca.DM(fs.b), ca.DM(fs.b_u)

    def f(x: Any, t: Any) -> Any:
        """The field (9) and the running cost at state ``x`` and time ``t`` (CasADi)."""
        p = x[:2]
        u = um * structured_casadi((p[0] - tx) / r, (p[1] - ty) / r, th)
        dp = ca.mtimes(A, p) + u * (ca.mtimes(B, p) + bu) + b
        dist = ca.sqrt((p[0] - tx) ** 2 + (p[1] - ty) ** 2 + (delta * r) ** 2)
        return ca.vertcat(dp, (t / T_h) * dist / (r * T_h))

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
    # -- NLP variables: θ and the node states of every trajectory ------------------------------
    opti = ca.Opti()
    theta = opti.variable(THETA_DIM)
    # node states in normalized coordinates W = (z_F − z_F*)/r, so that the NLP (variables,
    # constraints, tolerances) is the same for every u_max of a scale-invariant problem
    W = opti.variable(2, n * (n_int + 1))
    tgt = ca.DM([tx, ty])
    S = ca.repmat(tgt, 1, n * (n_int + 1)) + r * W
    idx_start = np.array([i * (n_int + 1) + j for i in range(n) for j in range(n_int)])
    idx_next = idx_start + 1
    t0s = np.tile(np.arange(n_int) * K * h, n)
    starts = S[:, idx_start.tolist()]
    out = mapped(ca.vertcat(starts, ca.DM.zeros(1, n_nodes)), ca.DM(t0s).T, ca.repmat(theta, 1, n_nodes))
    opti.subject_to((out[:2, :] - ca.repmat(tgt, 1, n_nodes)) / r == W[:, idx_next.tolist()])
    opti.subject_to(W[:, (np.arange(n) * (n_int + 1)).tolist()] == ca.DM(((xi - [tx, ty]) / r).T))
    J = ca.sum2(out[2, :]) / n
    opti.minimize(J)
    for i, nm in enumerate(THETA_NAMES):
        lo, hi = THETA_BOUNDS[nm]
        opti.subject_to(opti.bounded(lo, theta[i], hi))
    # warm start: the trajectories of the starting law under the same RK4
    traj = _rk4_numpy(law0, fs, xi, h, n_int * K)
    S0 = traj[:: K].transpose(1, 0, 2).reshape(-1, 2)
    W0 = (S0 - [tx, ty]) / r
    opti.set_initial(W, W0.T)
    opti.set_initial(theta, ca.DM(th0))
    cost_fn = ca.Function("J", [theta, W], [J])
    cost_start = float(cost_fn(ca.DM(th0), ca.DM(W0.T)))
    training = {"n_train": n, "seed": seed, "horizon_r": horizon, "step_r": step,
                "steps_per_interval": K, "n_intervals": n_int, "delta": delta,
                "cost": "mean over training states of ∫ (t/T_h) sqrt(x̄²+ȳ²+δ²r²) dt / (r T_h)"}

    def remeasure(th: tuple[float, ...]) -> float:
        """J(θ) on a consistent trajectory of the law θ (IPOPT's last iterate may violate continuity)."""
        tr = _rk4_numpy(structured_law(um, th, center=center), fs, xi, h, n_int * K)
        Wt = (tr[::K].transpose(1, 0, 2).reshape(-1, 2) - [tx, ty]) / r
        return float(cost_fn(ca.DM(th), ca.DM(Wt.T)))

    nlp = solve_training_nlp(opti, theta, J, theta_start=th0, cost_start=cost_start, max_iter=max_iter,
                             remeasure=remeasure, on_iteration=on_iteration)
    status, message, theta_opt, cost, iters = nlp.status, nlp.message, nlp.theta, nlp.cost, nlp.iterations
    history = nlp.history
    law = structured_law(um, theta_opt, trained_on=training, center=center)
    law = dataclasses.replace(law, certificate=half_plane_gas_certificate(problem, law))
    # discretization check: the NLP's RK4 step h against h/4 on the training set (end states)
    coarse = _rk4_numpy(law, fs, xi, h, n_int * K)[-1]
    fine = _rk4_numpy(law, fs, xi, h / 4, 4 * n_int * K)[-1]
    rk4_dev = float(np.max(np.hypot(*(coarse - fine).T)) / r)
    if rk4_dev > 0.05:
        message += (f"; warning: the NLP's RK4 step is too coarse for this law (end states move by "
                    f"{rk4_dev:.3g} r with h/4)")
    return SynthesisResult(law=law, status=status, message=message, theta=theta_opt, theta_start=th0,
                           cost_start=cost_start, cost=cost, iterations=iters,
                           solve_time_s=time.perf_counter() - t_start,
                           training=training | {"history": history,
                                                "rk4_max_end_deviation_r": rk4_dev})
