"""The ``--observer`` option of ``designkit simulate``: its kinds and parameters, parsed in one place.

A new kind adds one entry to :data:`OBSERVER_KINDS` and one branch to :func:`build_observer`
(the command reads only the returned :class:`ObserverChoice`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.observers.kalman import KalmanLikeObserver
from designkit.observers.switched import SwitchedKalmanDesign
from designkit.observers.window_gramian import WindowGramian
from designkit.systems import Problem

__all__ = ["OBSERVER_KINDS", "OBSERVER_HELP", "ObserverChoice", "build_observer"]

#: the kinds of ``--observer`` and what each is.
OBSERVER_KINDS: dict[str, str] = {
    "constant": "the constant gain (6) (the drone's K' = (α, 2, 0), another problem's LMI design)",
    "kalman": "the Kalman-like observer (K1)–(K2): --theta, --s0-scale",
    "switched-kalman": "Brivadis & Sacchelli's switched Kalman-like design: --theta, --s0-scale, --window, "
                       "--gamma, --t-obs, --t-stab, --g-min, --u-obs, --feedback-gain, --unbounded",
}

OBSERVER_HELP = "Observer: " + "; ".join(f"{k} = {v}" for k, v in OBSERVER_KINDS.items()) + "."


@dataclass(frozen=True)
class ObserverChoice:
    """What ``--observer`` and its parameters resolve to.

    Attributes
    ----------
    kind : str
        A key of :data:`OBSERVER_KINDS`.
    observer : KalmanLikeObserver or None
        The Kalman-like observer (kinds ``kalman`` and ``switched-kalman``).
    design : SwitchedKalmanDesign or None
        The switched design (kind ``switched-kalman``).
    law : FeedbackLaw or None
        The affine law λ(ẑ) = sat(−k'ẑ) of ``--feedback-gain`` (or the rotor's default), when the
        kind has one; None: the command's ``--law``.
    """

    kind: str
    observer: KalmanLikeObserver | None = None
    design: SwitchedKalmanDesign | None = None
    law: FeedbackLaw | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON ``observer`` object of the kinds other than ``constant``."""
        if self.design is not None:
            return self.design.to_dict()
        return self.observer.to_dict() if self.observer is not None else {"kind": self.kind}


def _num(name: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        kind = "a positive" if positive else ("a non-negative" if nonneg else "a finite")
        raise ValueError(f"{name} must be {kind} finite number; got {value!r}")
    return v


def build_observer(problem: Problem, kind: str, *, theta: float = 1.0, s0_scale: float = 1.0,
                   window: float = 1.0, gamma: float = 10.0, t_obs: float = 2.0, t_stab: float = 3.0,
                   g_min: float = 5e-4, u_obs: float = 0.0, feedback_gain: str | None = None,
                   unbounded: bool = False) -> ObserverChoice:
    """Resolve ``--observer`` and its parameters for ``problem``.

    Parameters
    ----------
    problem : Problem
        The problem simulated.
    kind : str
        ``constant``, ``kalman`` or ``switched-kalman``.
    theta : float
        θ > 0 of (K2).
    s0_scale : float
        S(0) = s0_scale · I, > 0.
    window : float
        ΔT > 0 of the monitor (G1).
    gamma : float
        γ ≥ 0 of (G1).
    t_obs : float
        Observation phase length > 0.
    t_stab : float
        Minimal stabilization phase length > 0.
    g_min : float
        Threshold ≥ 0 on λ_min(G).
    u_obs : float
        Observation input.
    feedback_gain : str or None
        k of λ(ẑ) = sat(−k'ẑ) as "k1,k2,…" (default: the rotor's (1, 0), the authors'; required
        for switched-kalman on other problems; with kalman it replaces ``--law``).
    unbounded : bool
        Do not saturate λ (the authors' unbounded input).

    Returns
    -------
    ObserverChoice

    Raises
    ------
    ValueError
        If the kind is unknown or a parameter is out of range (the message names the option).
    """
    if kind not in OBSERVER_KINDS:
        raise ValueError(f"--observer must be one of {', '.join(OBSERVER_KINDS)}; got {str(kind)[:40]!r}")
    if kind == "constant":
        for flag, v in (("--feedback-gain", feedback_gain), ("--unbounded", unbounded or None)):
            if v is not None:
                raise ValueError(f"{flag} belongs to --observer switched-kalman or kalman, not constant")
        return ObserverChoice(kind)
    th = _num("--theta", theta, positive=True)
    sc = _num("--s0-scale", s0_scale, positive=True)
    obs = KalmanLikeObserver(problem.system, th, sc)
    n = problem.system.n
    if feedback_gain is None:
        if problem.name != "rotor":
            if kind == "kalman":
                return ObserverChoice(kind, obs)
            raise ValueError(f"--feedback-gain is required for {problem.name!r} ({n} numbers k of "
                             "λ(ẑ) = sat(−k'ẑ))")
        k = np.array([1.0, 0.0])
    else:
        try:
            k = np.array([float(v) for v in str(feedback_gain).replace(",", " ").split()])
        except ValueError:
            raise ValueError(f"--feedback-gain: {feedback_gain!r} is not a list of numbers") from None
        if k.shape != (n,) or not np.all(np.isfinite(k)):
            raise ValueError(f"--feedback-gain needs {n} finite numbers for {problem.name!r}; "
                             f"got {feedback_gain!r}")
    if kind == "kalman":
        if unbounded:
            raise ValueError("--unbounded belongs to --observer switched-kalman")
        d0 = SwitchedKalmanDesign(problem, obs, gain=k)
        return ObserverChoice(kind, obs, law=d0.stabilizing_law())
    mon = WindowGramian(_num("--window", window, positive=True), _num("--gamma", gamma, nonneg=True))
    design = SwitchedKalmanDesign(problem, obs, gain=k, u_obs=_num("--u-obs", u_obs), monitor=mon,
                                  t_obs=_num("--t-obs", t_obs, positive=True),
                                  t_stab=_num("--t-stab", t_stab, positive=True),
                                  g_min=_num("--g-min", g_min, nonneg=True), bounded=not unbounded)
    return ObserverChoice(kind, obs, design)  # λ is the design's (integrated by simulate_switched)
