"""The switched Kalman-like design of Brivadis & Sacchelli for non-uniformly observable systems.

"Output feedback stabilization of non-uniformly observable state-affine systems by means of a
switched Kalman-like observer" (supplementary code: github.com/brivadis/SwitchedKalman).  The
plant (5) is observed by the Kalman-like observer (K1)–(K2) (:class:`KalmanLikeObserver`), and the
input switches between

* an **observation** phase: u = u_obs (an input at which (C, A(u_obs)) is observable; 0 for the
  rotor), for t_obs;
* a **stabilization** phase: u = λ(ẑ) for at least t_stab, and then as long as the monitor
  λ_min(G(t)) ≥ g_min, G the discounted sliding-window Gramian (G1) of
  :mod:`designkit.observers.window_gramian`; when it drops below, back to observation.

The feedback here is affine and saturated, λ(ẑ) = sat_{[u_min, u_max]}(u₀ − k'ẑ) — the authors'
rotor law is k = (1, 0), u₀ = 0, i.e. λ(x̂) = −x̂₁ (unbounded in their script; within the rotor's
[−2, 2] it is saturated).  The integrator is :func:`designkit.simulation.switched.simulate_switched`.

What is certified and what is only observed.  The identity (K3) holds for every input (exactly,
:func:`~designkit.observers.kalman_identity.kalman_identity`), so ε'Sε decays at rate θ in every
phase; convergence of ε needs S bounded below, which the observation phases (where the input is
observable) provide — the paper's theorem.  That the closed loop converges from a given set of
initial states with the stated parameters is what the simulations *observe*, not a certificate.

The authors' script differs from the stated rule in one place: in its stabilization phase it
checks λ_min(G) ≥ g_min at the dde23 mesh points of the whole continued stretch and, on a
failure, *truncates the solution back to the end of the t_stab phase* (``sol.x(:, 1:it)``) before
switching to observation, so a stabilization that lasts beyond t_stab is kept only if the
monitor never fails later.  designkit implements the rule as stated in the paper (switch at the
first grid time where λ_min(G) < g_min after t_stab).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.observers.kalman import KalmanLikeObserver
from designkit.observers.window_gramian import WindowGramian
from designkit.systems import Problem

__all__ = ["SwitchedKalmanDesign", "PHASE_KINDS", "rotor_switched_design"]

#: phase codes of the integrator: 0 observation, 1 stabilization (the mandatory t_stab),
#: 2 stabilization continued while λ_min(G) ≥ g_min.
PHASE_KINDS = ("observation", "stabilization", "stabilization")


def _nonneg(value: Any, name: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a finite number; got {name}={str(value)[:40]!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (positive and v == 0):
        kind = "positive" if positive else "non-negative"
        raise ValueError(f"{name} must be a {kind} finite number; got {name}={value!r}")
    return v


@dataclass(frozen=True, eq=False)
class SwitchedKalmanDesign:
    """The switched Kalman-like output feedback (see the module docstring).

    Parameters
    ----------
    problem : Problem
        The problem (its system (5) and input bounds; ``bounded=False`` ignores the bounds).
    observer : KalmanLikeObserver
        The observer (K1)–(K2) (θ, S(0)); the same θ in both phases, as in the authors' example.
    gain : (n,) array_like
        k of λ(ẑ) = sat(u₀ − k'ẑ).
    u_offset : float
        u₀ of λ.
    u_obs : float
        The observation input.
    monitor : WindowGramian
        ΔT and γ of (G1).
    t_obs, t_stab : float
        Durations > 0 of the observation phase and of the mandatory stabilization phase.
    g_min : float
        The threshold ≥ 0 on λ_min(G).
    bounded : bool
        Saturate λ and u_obs to the problem's [u_min, u_max] (False: the unbounded variant).

    Raises
    ------
    ValueError
        If an argument has the wrong type or is out of range, the observer observes another system,
        or (bounded) u_obs lies outside [u_min, u_max].
    """

    problem: Problem
    observer: KalmanLikeObserver
    gain: Any
    u_offset: float = 0.0
    u_obs: float = 0.0
    monitor: WindowGramian = field(default_factory=WindowGramian)
    t_obs: float = 2.0
    t_stab: float = 3.0
    g_min: float = 5e-4
    bounded: bool = True
    kind: str = "switched-kalman"

    def __post_init__(self) -> None:
        if not isinstance(self.problem, Problem):
            raise ValueError(f"problem must be a designkit Problem; got {type(self.problem).__name__}")
        if not isinstance(self.observer, KalmanLikeObserver):
            raise ValueError(f"observer must be a KalmanLikeObserver; got {type(self.observer).__name__}")
        if self.observer.system is not self.problem.system:
            raise ValueError("the observer observes another system than the problem's")
        if not isinstance(self.monitor, WindowGramian):
            raise ValueError(f"monitor must be a WindowGramian; got {type(self.monitor).__name__}")
        n = self.problem.system.n
        try:
            k = np.array(self.gain, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"gain must be {n} numbers; got {self.gain!r}") from exc
        if k.shape != (n,) or not np.all(np.isfinite(k)):
            raise ValueError(f"gain must be {n} finite numbers (the state has n = {n}); got {self.gain!r}")
        k.setflags(write=False)
        object.__setattr__(self, "gain", k)
        for nm in ("u_offset", "u_obs"):
            v = getattr(self, nm)
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
                    or not math.isfinite(float(v)):
                raise ValueError(f"{nm} must be a finite number; got {nm}={str(v)[:40]!r}")
            object.__setattr__(self, nm, float(v))
        object.__setattr__(self, "t_obs", _nonneg(self.t_obs, "t_obs", positive=True))
        object.__setattr__(self, "t_stab", _nonneg(self.t_stab, "t_stab", positive=True))
        object.__setattr__(self, "g_min", _nonneg(self.g_min, "g_min"))
        object.__setattr__(self, "bounded", bool(self.bounded))
        s = self.problem.system
        if self.bounded and not (s.u_min <= self.u_obs <= s.u_max):
            raise ValueError(f"u_obs = {self.u_obs:g} lies outside the input range "
                             f"[{s.u_min:g}, {s.u_max:g}]")

    @property
    def u_bounds(self) -> tuple[float, float]:
        """The saturation of λ: the problem's [u_min, u_max], or (−∞, ∞) when not bounded."""
        s = self.problem.system
        return (s.u_min, s.u_max) if self.bounded else (-math.inf, math.inf)

    def feedback(self, zhat: np.ndarray) -> np.ndarray:
        """λ(ẑ) = sat(u₀ − k'ẑ), vectorized over rows.

        Parameters
        ----------
        zhat : (..., n) ndarray
            Observer states.

        Returns
        -------
        ndarray
            Shape (...).
        """
        lo, hi = self.u_bounds
        return np.clip(self.u_offset - np.asarray(zhat, float) @ self.gain, lo, hi)

    def stabilizing_law(self) -> FeedbackLaw:
        """λ as a :class:`~designkit.feedback.law.FeedbackLaw` on the problem's feedback coordinates,
        saturated to [u_min, u_max] (the simulator's laws are bounded; for ``bounded=False`` use a
        problem with a bound the run never reaches).

        Returns
        -------
        FeedbackLaw
            u(ẑ_i, ẑ_j) = sat(u₀ − k_i ẑ_i − k_j ẑ_j), with a compiled ``kernel_source``.

        Raises
        ------
        ValueError
            If k has entries outside the two feedback coordinates.
        """
        s = self.problem.system
        i, j = self.problem.feedback_indices
        rest = [q for q in range(s.n) if q not in (i, j)]
        if np.any(self.gain[rest] != 0.0):
            raise ValueError("the gain k reads coordinates other than the problem's feedback coordinates")
        um, ul = s.u_max, s.u_min
        ki, kj, u0 = float(self.gain[i]), float(self.gain[j]), self.u_offset
        src = ("def law_u(xt, yt, p):\n"
               "    # p = (u_max, u0, k_i, k_j, u_min): sat(u0 - k_i xt - k_j yt)\n"
               "    return min(max(p[1] - p[2] * xt - p[3] * yt, p[4]), p[0])\n")
        return FeedbackLaw(
            name=f"sat({u0:g} − {ki:g} ẑ{i + 1} − {kj:g} ẑ{j + 1})", kind="affine", u_max=um,
            u_min=None if math.isclose(-ul, um) else ul,
            target=tuple(float(v) for v in self.problem.feedback_target), params={"gain": [ki, kj], "u0": u0},
            smoothness=0, numpy_fn=lambda xt, yt: np.clip(u0 - ki * xt - kj * yt, ul, um),
            kernel_source=src, kernel_params=(um, u0, ki, kj, ul))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: the observer, λ, the monitor and the switching parameters."""
        lo, hi = self.u_bounds
        return {
            "kind": self.kind,
            "observer": self.observer.to_dict(),
            "feedback": {"gain": self.gain.tolist(), "u_offset": self.u_offset,
                         "u_min": None if math.isinf(lo) else lo, "u_max": None if math.isinf(hi) else hi},
            "u_obs": self.u_obs,
            "monitor": self.monitor.to_dict(),
            "t_obs": self.t_obs,
            "t_stab": self.t_stab,
            "g_min": self.g_min,
            "bounded": self.bounded,
        }


def rotor_switched_design(problem: Problem, bounded: bool = True, theta: float = 1.0, S0: Any = 1.0,
                          window: float = 1.0, gamma: float = 10.0, t_obs: float = 2.0, t_stab: float = 3.0,
                          g_min: float = 5e-4) -> SwitchedKalmanDesign:
    """The authors' rotor example: λ(x̂) = −x̂₁, u_obs = 0, θ = 1, S(0) = I, ΔT = 1, γ = 10, t_obs = 2,
    t_stab = 3, g_min = 5e-4 (the defaults).

    Parameters
    ----------
    problem : Problem
        The rotor (:func:`designkit.problems.rotor`).
    bounded : bool
        Saturate λ to the rotor's [−u_max, u_max] (False: the authors' unbounded input).
    theta : float
        θ of (K2).
    S0 : float or (n, n) array_like
        S(0).
    window : float
        ΔT.
    gamma : float
        γ.
    t_obs : float
        Observation time.
    t_stab : float
        Minimal stabilization time.
    g_min : float
        Threshold on λ_min(G).

    Returns
    -------
    SwitchedKalmanDesign

    Raises
    ------
    ValueError
        If a parameter is out of range.
    """
    return SwitchedKalmanDesign(problem, KalmanLikeObserver(problem.system, theta, S0), gain=(1.0, 0.0),
                                monitor=WindowGramian(window, gamma), t_obs=t_obs, t_stab=t_stab,
                                g_min=g_min, bounded=bounded)
