"""The input u(t) = u(ẑ₂(t), ẑ₃(t)) along a closed-loop trajectory of the coupled system (7).

The loop (7),

    ż̂ = A ẑ + u(ẑ) B ẑ + b − K(α) C (ẑ − z),   ż = A z + u(ẑ) B z + b,

with the paper's gain K(α) = (αI + A')C' (:meth:`designkit.observers.ClosedLoop.paper`), is
integrated by the shared simulator (:func:`designkit.simulation.simulate`, ``engine="designkit"``
or ``"auto"``) or, with ``engine="scipy"``, by this module's DOP853 reference path (rtol = atol =
1e−10, dense output), which is an independent check of the simulator, not a fallback: a
simulator failure is an error or the simulator's own status, never a silent switch of engine.
The result is a :class:`designkit.observability.loop.ClosedLoopInput`, whose input signal the
Gramian along the loop (:mod:`designkit.observability.gramian`) consumes.  The module lives in
``analysis`` because it runs the simulator, which sits above ``observability`` in the pipeline.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from scipy.integrate import solve_ivp

from designkit.feedback.law import FeedbackLaw
from designkit.observability.loop import PAPER_X0, PAPER_ZHAT0, ClosedLoopInput, z0_from_original_state
from designkit.observers.constant_gain import ClosedLoop
from designkit.simulation import simulate
from designkit.systems import Problem

__all__ = ["closed_loop_input"]


def _scipy_loop(loop: ClosedLoop, z0: np.ndarray, zhat0: np.ndarray, t_final: float,
                n_samples: int) -> ClosedLoopInput:
    """(7) by scipy's DOP853 (rtol = atol = 1e−10, max step 0.05, dense output)."""
    problem, law = loop.problem, loop.law
    sysm = problem.system
    n = sysm.n
    KC = loop.K @ sysm.C
    i, j = problem.feedback_indices[:2]
    A, B, b, b_u = sysm.A, sysm.B, sysm.b, sysm.b_u

    def _rhs(t: float, w: np.ndarray) -> np.ndarray:
        z, zh = w[:n], w[n:]
        u = float(law(zh[i], zh[j]))
        dz = A @ z + u * (B @ z + b_u) + b
        dzh = A @ zh + u * (B @ zh + b_u) + b - KC @ (zh - z)
        return np.concatenate([dz, dzh])

    ts = np.linspace(0.0, t_final, n_samples)
    sol = solve_ivp(_rhs, (0.0, t_final), np.concatenate([z0, zhat0]), method="DOP853",
                    t_eval=ts, rtol=1e-10, atol=1e-10, dense_output=True, max_step=0.05)
    z, zh = sol.y[:n].T, sol.y[n:].T
    u = np.asarray(law(zh[:, i], zh[:, j]), dtype=float)

    def _dense_u(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        y = sol.sol(np.clip(s.ravel(), 0.0, t_final))
        return np.asarray(law(y[n + i], y[n + j]), dtype=float).reshape(s.shape)

    return ClosedLoopInput(t=sol.t, u=u, z=z, zhat=zh, engine="scipy",
                           status="ok" if sol.success else f"failed: {sol.message}",
                           dense_u=_dense_u if sol.success else None)


def _designkit_loop(loop: ClosedLoop, z0: np.ndarray, zhat0: np.ndarray, t_final: float,
                    n_samples: int, options: dict[str, Any]) -> ClosedLoopInput:
    """(7) by the shared simulator; its status is passed on unchanged."""
    traj = simulate(loop.problem, loop.law, loop.alpha, z0=z0, zhat0=zhat0, t_final=t_final,
                    t_eval=np.linspace(0.0, t_final, n_samples), **options)
    return ClosedLoopInput(t=np.asarray(traj.t, dtype=float), u=np.asarray(traj.u, dtype=float),
                           z=np.asarray(traj.z, dtype=float), zhat=np.asarray(traj.zhat, dtype=float),
                           engine="designkit", status=str(traj.status))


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

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law u(ẑ₂, ẑ₃).
    alpha : float
        The observer's tuning parameter α > 0 (gain K' = (α, 2, 0) for the drone).
    x0 : sequence of 3 floats, optional
        The original-frame initial state (x, y, θ), mapped to z(0) by (3); default the paper's
        Figure-2 start (3, 5, π/4).  Ignored when ``z0`` is given.
    z0 : sequence of floats, optional
        The initial plant state z(0) (takes precedence over ``x0``).
    zhat0 : sequence of floats, optional
        The initial observer state ẑ(0); default the paper's (−7, 5, 4).
    t_final : float, optional
        The horizon > 0.
    n_samples : int, optional
        Number of equally spaced samples on [0, t_final] (≥ 2).
    engine : {"auto", "designkit", "scipy"}, optional
        "auto" and "designkit": the shared simulator; "scipy": this module's DOP853 reference path.
    simulator_options : dict, optional
        Keyword arguments passed to :func:`designkit.simulation.simulate` (e.g. ``{"engine":
        "numpy"}``).

    Returns
    -------
    ClosedLoopInput
        The samples, the engine used and its status (the simulator's own status string).

    Raises
    ------
    ValueError
        If an argument is invalid (α ≤ 0, a non-finite or wrongly shaped state, an unknown engine)
        or the simulator rejects its input.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a Problem; got {type(problem).__name__}")
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a FeedbackLaw; got {type(law).__name__}")
    loop = ClosedLoop.paper(problem, law, alpha)  # validates α once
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
    if engine == "scipy":
        return _scipy_loop(loop, z0v, zh, tf, int(n_samples))
    return _designkit_loop(loop, z0v, zh, tf, int(n_samples), simulator_options or {})
