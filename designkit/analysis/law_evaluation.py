"""Evaluation of feedback laws on a fixed set of initial states of (9).

The evaluation set of the feedback issue: N initial states (x̃, ỹ) uniform in [−10r, 10r]²
(numpy ``default_rng(seed)``), horizon t_f, target neighbourhood ‖(x̃, ỹ) − (0, −r)‖ < tol·r.
Per law: the fraction of states reaching the neighbourhood, the median and maximum time to
reach it; and the time-optimal reference (:mod:`designkit.feedback.time_optimal`).

The state-feedback loop (9) is integrated by the shared simulator
(:func:`designkit.simulation.simulate_feedback_batch`, compiled fast path); ``engine="scipy"``
uses scipy's LSODA instead (an independent reference that copes with the stiffness of the laws'
transition bands).  This module lives in ``analysis`` because it runs the simulator, which sits
above ``feedback`` in the pipeline.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from designkit.feedback.law import FeedbackLaw
from designkit.feedback.subsystem import feedback_subsystem
from designkit.feedback.time_optimal import time_optimal
from designkit.simulation import simulate_feedback_batch
from designkit.systems import Problem

__all__ = ["LawEvaluation", "evaluation_states", "evaluate_law", "time_optimal_times"]


@dataclass(frozen=True)
class LawEvaluation:
    """Reach statistics of one law on an evaluation set.

    Attributes
    ----------
    law_name : str
        Name of the law.
    n : int
        Number of initial states.
    fraction_reached : float
        Fraction reaching the target neighbourhood within the horizon.
    median_time : float
        Median time to reach it (∞ when fewer than half reach it).
    max_time : float
        Maximum time (∞ unless all reach it).
    horizon : float
        The horizon t_f.
    tol : float
        Neighbourhood radius in units of r.
    engine : str
        The integrator used.
    wall_time_s : float
        Wall time of the evaluation.
    times : ndarray
        Per-state time to target (NaN: not reached).
    final_distance : ndarray
        Per-state final ‖(x̃, ỹ) − target‖/r.
    """

    law_name: str
    n: int
    fraction_reached: float
    median_time: float
    max_time: float
    horizon: float
    tol: float
    engine: str
    wall_time_s: float
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    final_distance: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def median_final_distance_r(self) -> float:
        """Median of ‖(x̃, ỹ) − (0, −r)‖/r at the end of each run (the event time or the horizon)."""
        return float(np.median(self.final_distance)) if self.final_distance.size else math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready statistics (non-finite times as None)."""
        def _num(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {"law": self.law_name, "n": self.n, "fraction_reached": self.fraction_reached,
                "median_time": _num(self.median_time), "max_time": _num(self.max_time),
                "horizon": self.horizon, "tol_r": self.tol, "engine": self.engine,
                "median_final_distance_r": _num(self.median_final_distance_r),
                "wall_time_s": self.wall_time_s}


def evaluation_states(problem: Problem, n: int = 200, seed: int = 0, half_width: float = 10.0) -> np.ndarray:
    """n states (x̃, ỹ) uniform in [−w r, w r]², w = ``half_width``, from ``default_rng(seed)``.

    Parameters
    ----------
    problem : Problem
        The problem (its radius r).
    n : int, optional
        Number of states.
    seed : int, optional
        Seed of ``numpy.random.default_rng``.
    half_width : float, optional
        w: the square is [−w r, w r]².

    Returns
    -------
    ndarray
        (n, 2) states.

    Raises
    ------
    ValueError
        If ``n`` is not a positive integer.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer; got {n!r}")
    r = problem.r
    return np.random.default_rng(seed).uniform(-half_width * r, half_width * r, size=(int(n), 2))


def _scipy_times(problem: Problem, law: FeedbackLaw, states: np.ndarray, horizon: float,
                 tol_abs: float) -> tuple[np.ndarray, np.ndarray]:
    fs = feedback_subsystem(problem)
    tx, ty = fs.target

    def _rhs(_t: float, s: np.ndarray) -> list[float]:
        u = float(law(s[0], s[1]))
        fx, fy = fs.field(s[0], s[1], u)
        return [fx, fy]

    def _reached(_t: float, s: np.ndarray) -> float:
        return math.hypot(s[0] - tx, s[1] - ty) - tol_abs

    _reached.terminal = True  # type: ignore[attr-defined]
    _reached.direction = -1  # type: ignore[attr-defined]
    out = np.full(states.shape[0], np.nan)
    final = np.empty((states.shape[0], 2))
    for i, s0 in enumerate(states):
        final[i] = s0
        if _reached(0.0, s0) < 0:
            out[i] = 0.0
            continue
        sol = solve_ivp(_rhs, (0.0, horizon), s0, method="LSODA", events=_reached, rtol=1e-8, atol=1e-10)
        final[i] = sol.y[:, -1]
        if sol.t_events[0].size:
            out[i] = float(sol.t_events[0][0])
    return out, final


def evaluate_law(problem: Problem, law: FeedbackLaw, states: Any = None, *, horizon: float = 3000.0,
                 tol: float = 0.05, engine: str = "auto", simulator_engine: str = "auto",
                 method: str = "auto") -> LawEvaluation:
    """Fraction reaching ‖(x̃, ỹ) − (0, −r)‖ < tol·r within ``horizon``, median and max time.

    Parameters
    ----------
    problem : Problem
        The problem; its feedback loop (9) is integrated.
    law : FeedbackLaw
        The law u(x̃, ỹ).
    states : (N, 2) array_like, optional
        Initial states (x̃, ỹ); default :func:`evaluation_states` (200, seed 0).
    horizon : float, optional
        The horizon t_f > 0.
    tol : float, optional
        Radius of the target neighbourhood in units of r.
    engine : {"auto", "simulator", "scipy"}, optional
        "auto" or "simulator": the shared simulator; "scipy": scipy's LSODA (reference).
    simulator_engine : str, optional
        Passed to the simulator ("auto"/"compiled": numba kernel of the law, compiled once per
        law; "numpy": no compilation, slower per step).
    method : str, optional
        The Runge–Kutta pair, passed to the simulator (:func:`designkit.simulation.choose_method`).

    Returns
    -------
    LawEvaluation
        The reach statistics and the per-state times.

    Raises
    ------
    ValueError
        If ``engine`` is unknown, ``horizon`` or ``tol`` is not positive and finite, or ``states``
        is not a finite (N, 2) array.
    """
    if engine not in ("auto", "simulator", "scipy"):
        raise ValueError(f"engine must be 'auto', 'simulator' or 'scipy'; got {engine!r}")
    if not (math.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon must be a positive finite number; got {horizon!r}")
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a positive finite number (in units of r); got {tol!r}")
    X = evaluation_states(problem) if states is None else np.asarray(states, dtype=float)
    if X.ndim != 2 or X.shape[1] != 2 or not np.all(np.isfinite(X)):
        raise ValueError(f"states must be a finite (N, 2) array of (x̃, ỹ); got shape {X.shape}")
    tol_abs = tol * problem.r
    t0 = time.perf_counter()
    used = engine
    times = None
    if engine in ("auto", "simulator"):
        res = simulate_feedback_batch(problem, law, X, t_final=horizon, target_tol=tol_abs,
                                      engine=simulator_engine, method=method)
        times = np.asarray(res.time_to_target, dtype=float)
        final = np.asarray(res.final_z, dtype=float)[:, list(problem.feedback_indices)]
        used = f"simulator/{res.engine}"
    else:
        times, final = _scipy_times(problem, law, X, horizon, tol_abs)
        used = "scipy/LSODA"
    final_distance = np.hypot(*(final - problem.feedback_target).T) / problem.r
    ok = np.isfinite(times)
    return LawEvaluation(
        law_name=law.name, n=int(X.shape[0]), fraction_reached=float(np.mean(ok)),
        median_time=float(np.median(times[ok])) if ok.all() else (
            float(np.median(np.where(ok, times, np.inf))) if ok.any() else math.inf),
        max_time=float(np.max(times)) if ok.all() else math.inf,
        horizon=float(horizon), tol=float(tol), engine=used, wall_time_s=time.perf_counter() - t0,
        times=times, final_distance=final_distance)


def time_optimal_times(problem: Problem, states: Any, **kw: Any) -> tuple[np.ndarray, list[str]]:
    """Minimum times (CasADi OCP, brute-force initial guess) for each state; NaN where it failed.

    Parameters
    ----------
    problem : Problem
        The problem.
    states : (N, 2) array_like
        Initial states (x̃, ỹ).
    **kw : Any
        Passed to :func:`designkit.feedback.time_optimal.time_optimal`.

    Returns
    -------
    (ndarray, list of str)
        The minimum times (NaN where the OCP failed) and the OCP statuses.
    """
    X = np.asarray(states, dtype=float)
    T = np.full(X.shape[0], np.nan)
    statuses = []
    for i, s in enumerate(X):
        res = time_optimal(problem, tuple(s), **kw)
        statuses.append(res.status)
        if res.ok:
            T[i] = res.T
    return T, statuses
