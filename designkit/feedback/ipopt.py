"""IPOPT's solve of a law-training NLP and the honest reading of its outcome (shared by both syntheses).

The drone's structured synthesis (:mod:`designkit.feedback.synthesis`) and the general smooth bounded
one (:mod:`designkit.feedback.general_synthesis`) build different multiple-shooting NLPs — parameters
θ, node states W, cost J(θ, W) — but solve them and read IPOPT's answer the same way:

- IPOPT with ``print_level`` 0, ``tol`` 10⁻⁶, ``acceptable_tol`` 10⁻⁴, at most ``max_iter``
  iterations, the cost recorded at every iteration;
- ``Solve_Succeeded`` → ``optimal``, any other return IPOPT counts as a solution → ``acceptable``;
- ``Maximum_Iterations_Exceeded`` with a finite θ → ``max_iter``, and the cost re-measured on a
  trajectory of that θ (the last iterate may violate the continuity constraints, so its J is not the
  cost of any trajectory); any other failure → ``failed``, θ₀ kept;
- a result whose cost is not finite or not below J(θ₀) is ``failed`` and keeps θ₀, with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["NlpOutcome", "solve_training_nlp"]


@dataclass
class NlpOutcome:
    """What IPOPT's solve of a training NLP gave, read honestly.

    Attributes
    ----------
    status : str
        ``"optimal"``, ``"acceptable"``, ``"max_iter"`` or ``"failed"``.
    message : str
        IPOPT's return status and, when the start was kept, why.
    theta : tuple of float
        θ* (θ₀ when ``status`` is ``"failed"``).
    cost : float
        J(θ*) (J(θ₀) when ``status`` is ``"failed"``).
    iterations : int
        IPOPT's iteration count.
    history : list of float
        J at every iteration (NaN where IPOPT's debug value was unavailable).
    """

    status: str
    message: str
    theta: tuple[float, ...]
    cost: float
    iterations: int
    history: list[float] = field(default_factory=list)


def solve_training_nlp(
    opti: ca.Opti,
    theta: Any,
    J: Any,
    *,
    theta_start: tuple[float, ...],
    cost_start: float,
    max_iter: int,
    remeasure: Callable[[tuple[float, ...]], float],
    on_iteration: Callable[[int, float], None] | None = None,
) -> NlpOutcome:
    """Solve ``opti`` (minimize J over θ and the node states) with IPOPT and read its outcome.

    Parameters
    ----------
    opti : casadi.Opti
        The NLP, with its objective J, constraints and initial values set.
    theta : casadi.MX
        The decision variable θ of the law's parameters.
    J : casadi.MX
        The cost expression (for the per-iteration history and the cost at θ*).
    theta_start : tuple of float
        θ₀, kept when the solve fails or does not lower the cost.
    cost_start : float
        J(θ₀) on the start's own trajectories (``inf`` when they are not finite).
    max_iter : int
        IPOPT's iteration limit.
    remeasure : callable
        θ ↦ J(θ) on a trajectory of the law with parameters θ (continuity by construction); used for
        the last iterate when IPOPT stops at ``max_iter``.
    on_iteration : callable, optional
        Called as ``on_iteration(k, J_k)`` after each IPOPT iteration.

    Returns
    -------
    NlpOutcome
        Status, message, θ*, J(θ*), iterations and the cost history.
    """
    history: list[float] = []

    def callback(k: int) -> None:
        """IPOPT's per-iteration hook: record iteration ``k``'s cost and report it."""
        try:
            val = float(opti.debug.value(J))
        except Exception:  # pragma: no cover - debug values unavailable
            val = math.nan
        history.append(val)
        if on_iteration is not None:
            on_iteration(k, val)

    opti.callback(callback)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "max_iter": int(max_iter), "tol": 1e-6, "acceptable_tol": 1e-4,
                 "sb": "yes"})
    status, message, theta_opt, cost, iters = "failed", "", tuple(theta_start), cost_start, 0
    try:
        sol = opti.solve()
        stats = sol.stats()
        rs = str(stats.get("return_status", ""))
        status = "optimal" if rs == "Solve_Succeeded" else "acceptable"
        theta_opt = tuple(float(v) for v in np.asarray(sol.value(theta)).ravel())
        cost = float(sol.value(J))
        iters = int(stats.get("iter_count", 0))
        message = rs
    except RuntimeError as exc:
        stats = opti.stats()
        rs = str(stats.get("return_status", exc))
        iters = int(stats.get("iter_count", 0))
        message = f"IPOPT: {rs}"
        if rs == "Maximum_Iterations_Exceeded":
            th_dbg = tuple(float(v) for v in np.asarray(opti.debug.value(theta)).ravel())
            if all(math.isfinite(v) for v in th_dbg):
                status, theta_opt = "max_iter", th_dbg
                cost = float(remeasure(th_dbg))
    if status != "failed" and not (math.isfinite(cost) and cost <= cost_start):
        message += f"; J(θ*) = {cost:.6g} is not below J(θ₀) = {cost_start:.6g}, keeping θ₀"
        status, theta_opt, cost = "failed", tuple(theta_start), cost_start
    return NlpOutcome(status=status, message=message, theta=theta_opt, cost=cost, iterations=iters,
                      history=history)
