"""The feedback system (9) of the feedback coordinates, derived from the state-affine system (5).

For a problem whose feedback coordinates w = ẑ[idx] form a closed subsystem (for the drone rows 2–3
of (5) only involve z₂, z₃), the estimate obeys, along (8),

    ẇ = f(w, u) − inj · Cε,     f(w, u) = f₀(w) + u f₁(w),

with f the state-feedback loop (9) (drone: f = (u ỹ + 1, −u x̃)) and ``inj`` = (K(α))_idx the
injection of the output error into the feedback coordinates.  For the paper's gain family
K(α) = K₀ + αK₁ (:class:`designkit.observers.ConstantGainObserver`) the injection is independent of
α exactly when (K₁)_idx = 0 (drone: inj = (2, 0)); Section 3.3's bound needs that.

The symbols ``XT``, ``YT`` (x̃, ỹ) are the ones every strict Lyapunov function V of the cell
engine is written in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from designkit.feedback.subsystem import feedback_subsystem
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.systems import Problem

__all__ = ["FeedbackField", "feedback_field", "XT", "YT"]

XT = sp.Symbol("xt", real=True)
YT = sp.Symbol("yt", real=True)


@dataclass(frozen=True)
class FeedbackField:
    """f(w, u) = f₀(w) + u f₁(w) on the feedback coordinates w = ẑ[idx] (for the drone (9)).

    Along (8) the feedback coordinates obey ẇ = f(w, u) − inj · Cε, with ``inj`` = (K)_idx
    independent of α (drone: (2, 0)).

    Attributes
    ----------
    f0, f1 : tuple of two sympy expressions
        The drift f₀ and the input field f₁ of (9), in the symbols ``XT``, ``YT``.
    inj : tuple of two floats
        The injection (K)_idx of the output error into ẇ.
    target : tuple of two floats
        The target w* of (9) (drone: (0, −r)).
    u_max : float
        The input bound.
    """

    f0: tuple[sp.Expr, sp.Expr]
    f1: tuple[sp.Expr, sp.Expr]
    inj: tuple[float, float]
    target: tuple[float, float]
    u_max: float


def feedback_field(problem: Problem, observer: ConstantGainObserver | None = None) -> FeedbackField:
    """Derive the feedback system (9) of the feedback coordinates from (A, B, b, C) and the gain.

    Parameters
    ----------
    problem : Problem
        The problem; its rows idx = ``problem.feedback_indices`` of Az + uBz + b must not involve
        the other coordinates (for the drone rows 2–3 of (5) only involve z₂, z₃, which gives (9)).
    observer : ConstantGainObserver, optional
        The gain family K(α) = K₀ + αK₁; default the paper's, K = (αI + A')C'
        (:meth:`ConstantGainObserver.paper`).

    Returns
    -------
    FeedbackField
        f₀, f₁ of (9) in the symbols ``XT``, ``YT``, the injection (K₀)_idx, the target and u_max.

    Raises
    ------
    ValueError
        If the feedback coordinates do not close up as (9), the system has more than one output,
        or the injection (K(α))_idx depends on α ((K₁)_idx ≠ 0).
    """
    fs = feedback_subsystem(problem)  # ValueError unless the feedback coordinates close up as (9)
    sysm = problem.system
    if sysm.p != 1:
        raise ValueError(f"problem {problem.name!r}: a single output is needed (p = {sysm.p})")
    idx = list(problem.feedback_indices)
    f0 = fs.sympy_field(XT, YT, 0)
    f1 = fs.sympy_field(XT, YT, 1) - f0
    obs = ConstantGainObserver.paper(sysm) if observer is None else observer
    if obs.system is not sysm:
        raise ValueError(f"problem {problem.name!r}: the observer observes another system")
    if np.any(obs.K1[idx, 0] != 0.0):
        raise ValueError(f"problem {problem.name!r}: the injection into the feedback coordinates "
                         "depends on α; Section 3.3's bound does not apply as stated")
    inj = obs.K0[idx, 0]
    return FeedbackField(f0=(sp.expand(f0[0]), sp.expand(f0[1])), f1=(sp.expand(f1[0]), sp.expand(f1[1])),
                         inj=(float(inj[0]), float(inj[1])),
                         target=(float(problem.feedback_target[0]), float(problem.feedback_target[1])),
                         u_max=float(problem.u_max))
