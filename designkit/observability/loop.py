"""The input u(t) = u(ẑ₂(t), ẑ₃(t)) along a closed-loop trajectory of the coupled system (7).

Uses the shared simulator :func:`designkit.simulation.simulate` when it is available
(``engine="auto"`` or ``"designkit"``); otherwise (or with ``engine="scipy"``) integrates (7)
itself with scipy's DOP853,

    ẑ̂ = A ẑ + u(ẑ) B ẑ + b − K C (ẑ − z),   ż = A z + u(ẑ) B z + b,   K = (αI + A')C',

which is only the reference path of this module (not a second simulator for the library).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from designkit.feedback.law import FeedbackLaw
from designkit.observability.gramian import InputSignal
from designkit.observers.gains import paper_gain
from designkit.systems import Problem

__all__ = ["ClosedLoopInput", "closed_loop_input", "z0_from_original_state", "PAPER_X0", "PAPER_ZHAT0"]

PAPER_X0 = (3.0, 5.0, float(np.pi / 4))
"""Initial state (x₀, y₀, θ₀) = (3, 5, π/4) of the paper's Figure 2 (Section 4)."""
PAPER_ZHAT0 = (-7.0, 5.0, 4.0)
"""Initial observer state ẑ₀ = (−7, 5, 4) of the paper's Figure 2."""


@dataclass(frozen=True)
class ClosedLoopInput:
    """u(t) along one trajectory of (7).

    Attributes
    ----------
    t, u : (m,) samples
    z, zhat : (m, n) plant and observer states
    engine : "designkit" or "scipy"
    status : str, the simulator's status (or "ok" / the scipy message)
    dense_u : callable t ↦ u(t) from the integrator's dense output, or None
    """

    t: np.ndarray
    u: np.ndarray
    z: np.ndarray
    zhat: np.ndarray
    engine: str
    status: str
    dense_u: Callable[[np.ndarray], np.ndarray] | None = None

    def signal(self) -> InputSignal:
        """The input as an :class:`InputSignal`: the dense output if any, else the cubic spline of
        the samples (clipped to the sampled range of u, so it cannot overshoot the bounds)."""
        if self.dense_u is not None:
            return InputSignal(self.dense_u, float(self.t[0]), float(self.t[-1]),
                               f"closed-loop input ({self.engine}, dense output)")
        spline = CubicSpline(self.t, self.u)
        lo, hi = float(np.min(self.u)), float(np.max(self.u))
        return InputSignal(lambda s: np.clip(spline(s), lo, hi), float(self.t[0]),
                           float(self.t[-1]), f"closed-loop input ({self.engine}, cubic spline "
                           f"of {self.t.size} samples)")

    def zero_crossings(self) -> np.ndarray:
        """Times where u changes sign (linear interpolation between samples)."""
        s = np.sign(self.u)
        idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
        t0, t1, u0, u1 = self.t[idx], self.t[idx + 1], self.u[idx], self.u[idx + 1]
        return t0 - u0 * (t1 - t0) / (u1 - u0)


def z0_from_original_state(problem: Problem, x0: Sequence[float]) -> np.ndarray:
    """z(0) from an original-frame state (x, y, θ): (x̃, ỹ) = R(θ)(x, y) by (3), z = z(x̃, ỹ)."""
    if problem.reduced is None or problem.coordinates is None or problem.original is None:
        raise ValueError(f"problem {problem.name!r} has no original model; give z0 instead of x0")
    x = np.asarray(x0, dtype=float).reshape(-1)
    if x.shape != (len(problem.original.states),) or x.shape != (3,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be three finite numbers (x, y, θ); got {x0!r}")
    c, s = np.cos(x[2]), np.sin(x[2])
    w = (c * x[0] + s * x[1], -s * x[0] + c * x[1])
    f = sp.lambdify(problem.reduced.states, list(problem.coordinates), "math")
    return np.array(f(*w), dtype=float)


def _scipy_loop(problem: Problem, law: FeedbackLaw, alpha: float, z0: np.ndarray,
                zhat0: np.ndarray, t_final: float, n_samples: int) -> ClosedLoopInput:
    sysm = problem.system
    n = sysm.n
    K = paper_gain(sysm, alpha)
    KC = K @ sysm.C
    i, j = problem.feedback_indices[:2]
    A, B, b, b_u = sysm.A, sysm.B, sysm.b, sysm.b_u

    def rhs(t: float, w: np.ndarray) -> np.ndarray:
        z, zh = w[:n], w[n:]
        u = float(law(zh[i], zh[j]))
        dz = A @ z + u * (B @ z + b_u) + b
        dzh = A @ zh + u * (B @ zh + b_u) + b - KC @ (zh - z)
        return np.concatenate([dz, dzh])

    ts = np.linspace(0.0, t_final, n_samples)
    sol = solve_ivp(rhs, (0.0, t_final), np.concatenate([z0, zhat0]), method="DOP853",
                    t_eval=ts, rtol=1e-10, atol=1e-10, dense_output=True, max_step=0.05)
    z, zh = sol.y[:n].T, sol.y[n:].T
    u = np.asarray(law(zh[:, i], zh[:, j]), dtype=float)

    def dense_u(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        y = sol.sol(np.clip(s.ravel(), 0.0, t_final))
        return np.asarray(law(y[n + i], y[n + j]), dtype=float).reshape(s.shape)

    return ClosedLoopInput(t=sol.t, u=u, z=z, zhat=zh, engine="scipy",
                           status="ok" if sol.success else f"failed: {sol.message}",
                           dense_u=dense_u if sol.success else None)


def closed_loop_input(
    problem: Problem,
    law: FeedbackLaw,
    alpha: float,
    *,
    x0: Sequence[float] | None = PAPER_X0,
    z0: Sequence[float] | None = None,
    zhat0: Sequence[float] = PAPER_ZHAT0,
    t_final: float = 40.0,
    n_samples: int = 4001,
    engine: Literal["auto", "designkit", "scipy"] = "auto",
    simulator_options: dict[str, Any] | None = None,
) -> ClosedLoopInput:
    """Simulate (7) from (z(0), ẑ(0)) and return u(t) = u(ẑ₂, ẑ₃) with the states.

    ``z0`` takes precedence over ``x0``; the default is the paper's Figure-2 start
    (x₀, y₀, θ₀) = (3, 5, π/4), ẑ₀ = (−7, 5, 4).  ``engine``: "designkit" = the shared
    simulator (``simulator_options`` are passed to it, e.g. ``{"engine": "numpy"}``), "scipy" =
    this module's DOP853 reference path (rtol = atol = 1e−10, dense output), "auto" = the shared
    simulator when importable, falling back to scipy (with the reason in ``engine``) if it fails.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a Problem; got {type(problem).__name__}")
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a FeedbackLaw; got {type(law).__name__}")
    a = float(alpha)
    if not np.isfinite(a) or a <= 0:
        raise ValueError(f"alpha must be a positive finite number; got alpha={alpha!r}")
    tf = float(t_final)
    if not np.isfinite(tf) or tf <= 0:
        raise ValueError(f"t_final must be a positive finite number; got t_final={t_final!r}")
    if int(n_samples) < 2:
        raise ValueError(f"n_samples must be ≥ 2; got {n_samples!r}")
    if engine not in ("auto", "designkit", "scipy"):
        raise ValueError(f"engine must be 'auto', 'designkit' or 'scipy'; got {engine!r}")
    n = problem.system.n
    if z0 is not None:
        z0v = np.asarray(z0, dtype=float).reshape(-1)
    elif x0 is not None:
        z0v = z0_from_original_state(problem, x0)
    else:
        raise ValueError("give x0 (original-frame state) or z0")
    zh = np.asarray(zhat0, dtype=float).reshape(-1)
    for nm, v in (("z0", z0v), ("zhat0", zh)):
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{nm} must be {n} finite numbers; got {v.tolist()}")
    if engine in ("auto", "designkit"):
        try:
            from designkit.simulation import simulate  # the shared engine (issue 4)
        except ImportError:
            if engine == "designkit":
                raise ValueError("engine='designkit' but designkit.simulation.simulate is not "
                                 "available; use engine='scipy'") from None
        else:
            if engine == "designkit":
                return _designkit_loop(simulate, problem, law, a, z0v, zh, tf, int(n_samples),
                                       simulator_options or {})
            try:
                return _designkit_loop(simulate, problem, law, a, z0v, zh, tf, int(n_samples),
                                       simulator_options or {})
            except Exception as exc:  # the reference path still answers; say why
                res = _scipy_loop(problem, law, a, z0v, zh, tf, int(n_samples))
                return ClosedLoopInput(t=res.t, u=res.u, z=res.z, zhat=res.zhat,
                                       engine=f"scipy (shared simulator failed: {exc})",
                                       status=res.status, dense_u=res.dense_u)
    return _scipy_loop(problem, law, a, z0v, zh, tf, int(n_samples))


def _designkit_loop(simulate: Any, problem: Problem, law: FeedbackLaw, alpha: float,
                    z0: np.ndarray, zhat0: np.ndarray, t_final: float,
                    n_samples: int, options: dict[str, Any]) -> ClosedLoopInput:
    traj = simulate(problem, law, alpha, z0=z0, zhat0=zhat0, t_final=t_final,
                    t_eval=np.linspace(0.0, t_final, n_samples), **options)
    t = np.asarray(traj.t, dtype=float)
    zh = np.asarray(traj.zhat, dtype=float)
    i, j = problem.feedback_indices[:2]
    u = np.asarray(getattr(traj, "u", None) if getattr(traj, "u", None) is not None
                   else law(zh[:, i], zh[:, j]), dtype=float)
    return ClosedLoopInput(t=t, u=u, z=np.asarray(traj.z, dtype=float), zhat=zh,
                           engine="designkit", status=str(getattr(traj, "status", "ok")))
