"""Output feedback at an unobservable target by switching (Brivadis & Sacchelli), as a hybrid loop.

The plant is a planar ẋ = A x + B u measuring y = ‖x‖²/2, embedded as z = (x₁, x₂, y)
(:func:`designkit.problems.oscillator.norm_output_problem`; the built-in ``oscillator`` has A = J,
B = (0, 1)).  Its target x = 0 is reached with u = 0, where the output is constant on circles: the
target is unobservable.  Brivadis & Sacchelli's design ("A switching technique for output feedback
stabilization at an unobservable target") couples

* the **dissipative observer** dẑ/dt = A ẑ + u (B ẑ + b_u) − L(u)(C ẑ − y) with the gain affine in
  the *applied* input, L(u) = K₀ + u K₁ = (0, u, α) for the oscillator
  (:class:`~designkit.observers.input_affine.InputAffineObserver`; ‖ε‖ is non-increasing for every
  u, certified exactly), with
* a feedback **switched every T** (T = √2/‖B‖ = √2): an *observation* phase with the input
  u₁ = (‖x‖ + ‖x̂‖)/√2 = √y + ‖x̂‖/√2, computable from the measurement (‖x‖ = √(2y)) and the
  estimate, which makes the system observable along the phase (u₁ = 0 only at x = x̂ = 0), then a
  *stabilization* phase with u₂ = −K x̂ (K = 2B' = (0, 2)).  At the start of every observation
  phase (t = 2kT) the observer's output state is **reset** to the measurement: ẑ is moved by the
  smallest correction that makes C ẑ = y (for C = e₃': ẑ₃ := y), x̂ is left as it is.

In both phases the plant is driven by the input that is applied, and the observer's gain reads
that same input: ε̇ = (A + uB − L(u)C) ε with u = u₁ or u₂.  (The authors' published script
corrects the estimate with L(u₁) while it propagates the error with L(u₂) during the
stabilization phase, so its "plant" x = x̂ − ε is not driven by u₂ alone; ``examples/
oscillator_switching.py`` runs both and prints the difference.)

The hybrid loop is run by the shared batch simulator (:mod:`designkit.simulation.engine`'s
integrators, compiled kernel or numpy path): one integration per phase for all N trajectories at
once, the reset applied between the phases.  The two phase laws are one kernel source (the phase is
a parameter), reading (x̂₁, x̂₂) and the measured output s = y (``law_reads_output``) with the gain
K(u) (``gain_in_u``), so one compiled module serves both phases.  The inputs are saturated at
±u_max of the problem; :attr:`SwitchingResult.max_abs_u` says whether that was ever reached.

:func:`envelope_decay` fits the decay rate of the upper envelope of V = ‖x‖² + ‖x̂‖² along the
cycles (the maximum of V over each cycle, a least-squares line through log₁₀ of those maxima), as
the authors' Fig. 3 does for ‖x‖² + ‖ẑ‖².  The decay is observed, not certified: no theorem of the
paper applies to this loop (its Theorem 2 needs an observable target).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import validate_alpha
from designkit.observers.input_affine import InputAffineObserver
from designkit.simulation.engine import _check_manifold, _integrate, _states
from designkit.simulation.spec import STATUS_NAMES, LoopSpec, Options, _pos, build_spec
from designkit.systems import Problem

__all__ = [
    "OutputFeedbackLaw",
    "SwitchingDesign",
    "SwitchingResult",
    "EnvelopeFit",
    "simulate_switching",
    "envelope_decay",
    "PHASE_KINDS",
    "SwitchingStudy",
    "switching_study",
    "is_norm_output_problem",
    "unit_disc_pairs",
]

#: the two phases of a cycle, in order.
PHASE_KINDS = ("observation", "stabilization")

# one source for both phases: p = (phase, K₁, K₂, u_max), phase 1 observation / 0 stabilization
_PHASE_LAW_SOURCE = '''
def law_u(xt, yt, p, s):
    if p[0] > 0.5:
        u = math.sqrt(max(s, 0.0)) + math.sqrt(0.5 * (xt * xt + yt * yt))
    else:
        u = -(p[1] * xt + p[2] * yt)
    return min(max(u, -p[3]), p[3])
'''


def _reads_output_only(xt: Any, yt: Any) -> np.ndarray:
    raise ValueError("this law reads the measured output s too: evaluate it with law.with_output(xt, yt, s)")


@dataclass(frozen=True, eq=False)
class OutputFeedbackLaw(FeedbackLaw):
    """A feedback u(x̂₁, x̂₂, s) that reads the measured output s as well as two observer coordinates.

    Its kernel source is ``def law_u(xt, yt, p, s)`` and the simulator passes s = C₁ z + β₁ + w₁
    (a :class:`~designkit.simulation.spec.LoopSpec` with ``law_reads_output``); the numpy view is
    :meth:`with_output`.  Calling it with two arguments is an error (it needs s).

    Parameters
    ----------
    output_fn : callable (xt, yt, s) -> u
        The vectorized numpy view.
    **kwargs
        The fields of :class:`~designkit.feedback.law.FeedbackLaw` (``numpy_fn`` is set to a
        function that refuses two-argument calls).
    """

    output_fn: Any = None

    def with_output(self, xt: Any, yt: Any, s: Any) -> np.ndarray:
        """u(x̂₁, x̂₂, s), vectorized; arrays broadcast.

        Parameters
        ----------
        xt, yt : array_like
            The observer coordinates the law reads (x̂₁, x̂₂).
        s : array_like
            The measured output y.

        Returns
        -------
        ndarray
            u.
        """
        a = [np.asarray(v, dtype=float) for v in (xt, yt, s)]
        return np.asarray(self.output_fn(*a), dtype=float)


def _phase_law(phase: int, K: np.ndarray, u_max: float) -> OutputFeedbackLaw:
    k1, k2 = float(K[0]), float(K[1])
    kind = PHASE_KINDS[0] if phase else PHASE_KINDS[1]

    def fn(xt: np.ndarray, yt: np.ndarray, s: np.ndarray) -> np.ndarray:
        if phase:
            u = np.sqrt(np.maximum(s, 0.0)) + np.sqrt(0.5 * (xt * xt + yt * yt))
        else:
            u = -(k1 * xt + k2 * yt)
        return np.clip(u, -u_max, u_max)

    name = ("u₁ = (‖x‖ + ‖x̂‖)/√2 = √y + ‖x̂‖/√2" if phase else f"u₂ = −K x̂, K = ({k1:g}, {k2:g})")
    return OutputFeedbackLaw(
        name=f"{kind} input {name}, saturated at ±{u_max:g}", kind=f"switching_{kind}", u_max=u_max,
        target=(0.0, 0.0), params={"phase": kind, "K": [k1, k2]}, smoothness=0.0,
        numpy_fn=_reads_output_only, kernel_source=_PHASE_LAW_SOURCE,
        kernel_params=(1.0 if phase else 0.0, k1, k2, u_max), output_fn=fn)


@dataclass(frozen=True, eq=False)
class SwitchingDesign:
    """Brivadis & Sacchelli's switching design on a norm-output problem (module docstring).

    Parameters
    ----------
    problem : Problem
        A problem z = (x₁, x₂, y) with one output (the ``oscillator`` or a
        :func:`~designkit.problems.oscillator.norm_output_problem`); the laws read (ẑ₁, ẑ₂) =
        ``problem.feedback_indices``.
    T : float
        The duration T > 0 of each phase (a cycle is 2T).
    K : (2,) array_like
        The stabilizing gain of u₂ = −K x̂.
    alpha : float
        α > 0 of the observer gain L(u) = K₀ + uK₁ (:meth:`InputAffineObserver.dissipative`).

    Raises
    ------
    ValueError
        If T is not a positive finite number, K is not two finite numbers, α is not positive and
        finite, or the problem has not one output or no two feedback coordinates.
    """

    problem: Problem
    T: float
    K: np.ndarray
    alpha: float
    observer: InputAffineObserver = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.problem, Problem):
            raise ValueError(f"problem must be a designkit Problem; got {type(self.problem).__name__}")
        if self.problem.system.p != 1:
            raise ValueError(f"the switching design needs one output y; problem {self.problem.name!r} "
                             f"has p = {self.problem.system.p}")
        if len(self.problem.feedback_indices) != 2:
            raise ValueError("the switching design's laws read two observer coordinates x̂ = (ẑ_i, ẑ_j)")
        if isinstance(self.T, bool):
            raise ValueError(f"T must be a positive finite number; got T={self.T!r}")
        object.__setattr__(self, "T", _pos(self.T, "T"))
        try:
            K = np.array(self.K, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"K must be two finite numbers (K₁, K₂); got K={self.K!r}") from exc
        if K.shape != (2,) or not np.all(np.isfinite(K)):
            raise ValueError(f"K must be two finite numbers (K₁, K₂); got K={self.K!r}")
        K.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "alpha", validate_alpha(self.alpha))
        object.__setattr__(self, "observer", InputAffineObserver.dissipative(self.problem.system, self.alpha))

    @classmethod
    def authors(cls, problem: Problem, T: float | None = None, K: Any = None,
                alpha: float = 1.0) -> SwitchingDesign:
        """The authors' parameters: T = √2/‖B‖, K = 2B' (the oscillator's (0, 2)), α = 1.

        Parameters
        ----------
        problem : Problem
            The problem; B is its input vector on (x₁, x₂) (the first two entries of b_u).
        T : float or None, optional
            Phase duration; None: √2/‖B‖.
        K : (2,) array_like or None, optional
            Stabilizing gain; None: 2B'.
        alpha : float, optional
            The observer's α (default 1).

        Returns
        -------
        SwitchingDesign

        Raises
        ------
        ValueError
            As :class:`SwitchingDesign`, or if B = 0.
        """
        fi = list(problem.feedback_indices)
        Bv = np.asarray(problem.system.b_u, float)[fi]
        nb = float(np.linalg.norm(Bv))
        if nb == 0.0 and (T is None or K is None):
            raise ValueError(f"problem {problem.name!r} has no input vector B on x: give T and K")
        return cls(problem, math.sqrt(2.0) / nb if T is None else T, 2.0 * Bv if K is None else K, alpha)

    def laws(self) -> tuple[OutputFeedbackLaw, OutputFeedbackLaw]:
        """The observation and stabilization laws (saturated at ±u_max), one kernel source.

        Returns
        -------
        (OutputFeedbackLaw, OutputFeedbackLaw)
            u₁ and u₂.
        """
        um = self.problem.system.u_max
        return _phase_law(1, self.K, um), _phase_law(0, self.K, um)

    def specs(self) -> tuple[LoopSpec, LoopSpec]:
        """The loops of the two phases: plant, the observer with K(u), the phase's law.

        Returns
        -------
        (LoopSpec, LoopSpec)
            Observation and stabilization loops (``gain_in_u`` and ``law_reads_output`` set).
        """
        out = []
        for law in self.laws():
            base = build_spec(self.problem, law, "coupled")
            out.append(dataclasses.replace(
                base, K0=np.array(self.observer.K0, float), K1=np.array(self.observer.K1, float),
                observer=self.observer, gain_in_u=True, law_reads_output=True))
        return out[0], out[1]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: T, K, α, the observer and the two inputs."""
        return {"kind": "switching", "T": self.T, "K": self.K.tolist(), "alpha": self.alpha,
                "observer": self.observer.to_dict(),
                "inputs": {"observation": "u1 = (‖x‖ + ‖xhat‖)/sqrt(2) = sqrt(y) + ‖xhat‖/sqrt(2)",
                           "stabilization": "u2 = -K xhat"},
                "reset": "at each observation phase start, zhat moved so that C zhat = y",
                "u_saturation": self.problem.system.u_max}


@dataclass(frozen=True, eq=False)
class SwitchingResult:
    """Trajectories of the hybrid loop for N initial states.

    Attributes
    ----------
    t : (m,) ndarray
        Sample times (phase ends included; t = 0 first).
    z, zhat : (N, m, n) ndarray
        Plant and observer states at the samples (at a phase boundary the state at the end of the
        phase before it, i.e. before a reset; at t = 0 after the first reset; NaN after a
        trajectory stopped).
    u : (N, m) ndarray
        The applied input at the samples (the law of the phase that ends there; at t = 0 u₁).
    zhat_reset : (N, n_cycles, n) ndarray
        ẑ just after the reset at the start of each observation phase (t = 2kT).
    phases : list of (float, str)
        Start time and kind of every phase.
    status : (N,) array of str
        ``"horizon"`` (ran all cycles) or the simulator's stop status (``left_box``, ``non_finite``,
        ``max_steps``, ``step_too_small``).
    n_accepted : (N,) ndarray
        Accepted steps over all phases.
    engine : str
        ``"compiled"`` or ``"numpy"``.
    design : SwitchingDesign
        The design that was run.
    """

    t: np.ndarray
    z: np.ndarray
    zhat: np.ndarray
    u: np.ndarray
    zhat_reset: np.ndarray
    phases: list[tuple[float, str]]
    status: np.ndarray
    n_accepted: np.ndarray
    engine: str
    design: SwitchingDesign

    @property
    def V(self) -> np.ndarray:
        """‖x‖² + ‖x̂‖² at the samples, (N, m)."""
        i, j = self.design.problem.feedback_indices
        return (self.z[..., i] ** 2 + self.z[..., j] ** 2 + self.zhat[..., i] ** 2 + self.zhat[..., j] ** 2)

    @property
    def W(self) -> np.ndarray:
        """‖x‖² + ‖ẑ‖² at the samples (the authors' Fig. 3 quantity), (N, m)."""
        i, j = self.design.problem.feedback_indices
        return self.z[..., i] ** 2 + self.z[..., j] ** 2 + np.sum(self.zhat**2, axis=-1)

    @property
    def eps_norm(self) -> np.ndarray:
        """‖ε‖ = ‖ẑ − z‖ at the samples, (N, m)."""
        return np.sqrt(np.sum((self.zhat - self.z) ** 2, axis=-1))

    @property
    def max_abs_u(self) -> float:
        """The largest ‖u‖ at the samples (compare with u_max: the saturation was active if equal)."""
        return float(np.nanmax(np.abs(self.u))) if np.isfinite(self.u).any() else math.nan

    def to_dict(self, per_trajectory: bool = True) -> dict[str, Any]:
        """JSON-ready summary: the design, the phases, the final states and the statuses.

        Parameters
        ----------
        per_trajectory : bool, optional
            Include the final z, ẑ and V of each trajectory.

        Returns
        -------
        dict
        """
        V = self.V
        vals, cnt = np.unique(self.status, return_counts=True)
        d: dict[str, Any] = {
            "design": self.design.to_dict(),
            "phases": [{"t": float(t0), "kind": k} for t0, k in self.phases],
            "t_final": float(self.t[-1]),
            "counts": {str(v): int(c) for v, c in zip(vals, cnt, strict=True)},
            "max_abs_u": self.max_abs_u,
            "engine": self.engine,
        }
        if per_trajectory:
            d["status"] = self.status.tolist()
            d["final_z"] = self.z[:, -1].tolist()
            d["final_zhat"] = self.zhat[:, -1].tolist()
            d["final_V"] = V[:, -1].tolist()
        return d


def _reset(zhat: np.ndarray, z: np.ndarray, C: np.ndarray) -> np.ndarray:
    """ẑ + C'(CC')⁻¹(y − Cẑ): the smallest change of ẑ with C ẑ = y = C z (for C = e₃': ẑ₃ := y)."""
    Cr = C[0]
    innov = z @ Cr - zhat @ Cr
    return zhat + np.outer(innov / float(Cr @ Cr), Cr)


def simulate_switching(
    design: SwitchingDesign,
    x0: Any,
    xhat0: Any,
    n_cycles: int,
    *,
    samples_per_phase: int = 8,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    box: float = 1e6,
    max_steps: int = 100_000,
    method: str = "dop853",
    engine: str = "auto",
) -> SwitchingResult:
    """Run the hybrid loop of the module docstring for N initial states at once.

    Parameters
    ----------
    design : SwitchingDesign
        The design (problem, T, K, α).
    x0 : (N, 2) array_like
        Plant states x(0) (z(0) = (x, ‖x‖²/2) is built from them, on the manifold).
    xhat0 : (N, 2) array_like
        Estimates x̂(0); ẑ(0)'s output state is the measured y(0) (the reset of the first phase).
    n_cycles : int
        Number of cycles (observation + stabilization), ≥ 1.
    samples_per_phase : int, optional
        Samples per phase (≥ 1; equally spaced, the phase end included).
    rtol, atol : float, optional
        Tolerances of each phase's integration (default 1e-10 both).
    box : float, optional
        A trajectory with ‖z_k‖ or ‖ẑ_k‖ above it stops (``left_box``).
    max_steps : int, optional
        Step budget per trajectory and phase.
    method : str, optional
        ``"dop853"`` (default) or ``"dopri5"``.
    engine : str, optional
        ``"auto"``/``"compiled"`` (the numba kernel) or ``"numpy"``.

    Returns
    -------
    SwitchingResult

    Raises
    ------
    ValueError
        If an argument is out of range or of the wrong shape (the message names it).
    """
    if not isinstance(design, SwitchingDesign):
        raise ValueError(f"design must be a SwitchingDesign; got {type(design).__name__}")
    if isinstance(n_cycles, bool) or not isinstance(n_cycles, int | np.integer) or n_cycles < 1:
        raise ValueError(f"n_cycles must be a positive integer; got n_cycles={n_cycles!r}")
    if isinstance(samples_per_phase, bool) or not isinstance(samples_per_phase, int | np.integer) \
            or samples_per_phase < 1:
        raise ValueError(f"samples_per_phase must be a positive integer; got {samples_per_phase!r}")
    problem = design.problem
    n = problem.system.n
    i, j = problem.feedback_indices
    X0 = _states(x0, "x0", 2)
    XH0 = _states(xhat0, "xhat0", 2)
    if XH0.shape[0] != X0.shape[0]:
        raise ValueError(f"x0 and xhat0 must have the same number of rows; got {X0.shape[0]} and "
                         f"{XH0.shape[0]}")
    N = X0.shape[0]
    z0 = np.zeros((N, n))
    z0[:, i], z0[:, j] = X0[:, 0], X0[:, 1]
    C = problem.system.C
    out_idx = int(np.argmax(np.abs(C[0])))
    # the output coordinate y = ‖x‖²/2 of the embedding z = (x₁, x₂, y): the one C reads
    z0[:, out_idx] = 0.5 * (X0[:, 0] ** 2 + X0[:, 1] ** 2)
    _check_manifold(problem, z0)
    zh0 = z0.copy()
    zh0[:, i], zh0[:, j] = XH0[:, 0], XH0[:, 1]
    specs = design.specs()
    T = design.T
    opts = Options.build(p=1, t_final=T, rtol=rtol, atol=atol, max_steps=max_steps, box=box,
                         target_tol=1e-300, eps_tol=1e-300, stop_on_target=False,
                         t_eval=np.linspace(0.0, T, samples_per_phase + 1)[1:], method=method)
    m = 1 + 2 * n_cycles * samples_per_phase
    t_all = np.zeros(m)
    Zs = np.full((N, m, n), np.nan)
    ZHs = np.full((N, m, n), np.nan)
    Us = np.full((N, m), np.nan)
    ZR = np.full((N, n_cycles, n), np.nan)
    Y = np.concatenate([z0, zh0, np.zeros((N, 1))], axis=1)
    status = np.full(N, "horizon", dtype=object)
    alive = np.ones(N, dtype=bool)
    nacc = np.zeros(N, dtype=np.int64)
    phases: list[tuple[float, str]] = []
    eng = "compiled"
    laws = [sp_.law for sp_ in specs]
    col = 1
    for k in range(2 * n_cycles):
        ph = k % 2  # 0 observation, 1 stabilization
        t0 = k * T
        phases.append((t0, PHASE_KINDS[ph]))
        if ph == 0:
            Y[alive, n:2 * n] = _reset(Y[alive, n:2 * n], Y[alive, :n], C)
            ZR[alive, k // 2] = Y[alive, n:2 * n]
        if k == 0:
            Zs[:, 0], ZHs[:, 0] = Y[:, :n], Y[:, n:2 * n]
            Us[:, 0] = laws[0].with_output(Y[:, n + i], Y[:, n + j], Y[:, :n] @ C[0])
        idx = np.nonzero(alive)[0]
        sl = slice(col, col + samples_per_phase)
        t_all[sl] = t0 + opts.t_eval
        if idx.size == 0:
            col += samples_per_phase
            continue
        raw, eng = _integrate(specs[ph], opts, np.ascontiguousarray(Y[idx]), np.zeros(idx.size), None, engine)
        S = raw["samples"]
        Zs[idx, sl] = S[:, :, :n]
        ZHs[idx, sl] = S[:, :, n:2 * n]
        Us[idx, sl] = laws[ph].with_output(S[:, :, n + i], S[:, :, n + j], S[:, :, :n] @ C[0])
        nacc[idx] += raw["n_accepted"]
        Y[idx] = raw["Y"]
        st = raw["status"]
        stopped = st != 1  # 1 = horizon: the phase ran to its end
        for r, code in zip(idx[stopped], st[stopped], strict=True):
            status[r] = STATUS_NAMES[int(code)]
            alive[r] = False
        col += samples_per_phase
    return SwitchingResult(t=t_all, z=Zs, zhat=ZHs, u=Us, zhat_reset=ZR, phases=phases,
                           status=status.astype(str), n_accepted=nacc, engine=eng, design=design)


@dataclass(frozen=True)
class EnvelopeFit:
    """A least-squares line through log₁₀ of the per-cycle maxima of V.

    Attributes
    ----------
    slope : float
        d log₁₀(V_max)/dt over the fitted cycles (negative: decay).
    intercept : float
        log₁₀ V_max extrapolated to t = 0.
    rate : float
        The exponential rate λ = −slope · ln 10 (V_max ≈ 10^intercept · e^{−λ t}).
    factor_per_unit_time : float
        10^slope (the authors' Fig. 3 legend "c × r^t" writes r).
    t_cycles : ndarray
        End times of the cycles.
    v_max : ndarray
        The maximum of V over each cycle.
    fitted_from : int
        Index of the first fitted cycle (the fit uses cycles fitted_from … fitted_to − 1).
    fitted_to : int
        One past the last fitted cycle.
    residual_max : float
        The largest |log₁₀ V_max − line| over the fitted cycles.
    power_exponent : float
        The slope of log₁₀ V_max against log₁₀ t over the same cycles (V_max ≈ c t^power_exponent):
        the alternative to an exponential, for a decay that slows down.
    power_residual_max : float
        The largest |log₁₀ V_max − line| of that log-log fit.
    """

    slope: float
    intercept: float
    rate: float
    factor_per_unit_time: float
    t_cycles: np.ndarray
    v_max: np.ndarray
    fitted_from: int
    fitted_to: int
    residual_max: float
    power_exponent: float = math.nan
    power_residual_max: float = math.nan

    def predict(self, t: Any) -> np.ndarray:
        """The fitted envelope 10^(intercept + slope t).

        Parameters
        ----------
        t : array_like
            Times.

        Returns
        -------
        ndarray
        """
        return 10.0 ** (self.intercept + self.slope * np.asarray(t, dtype=float))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"slope_log10_per_time": self.slope, "intercept_log10": self.intercept, "rate": self.rate,
                "factor_per_unit_time": self.factor_per_unit_time,
                "fitted_cycles": [self.fitted_from, self.fitted_to],
                "residual_max_log10": self.residual_max, "power_exponent": self.power_exponent,
                "power_residual_max_log10": self.power_residual_max, "v_max_first": float(self.v_max[0]),
                "v_max_last": float(self.v_max[-1]), "t_last": float(self.t_cycles[-1])}


def envelope_decay(result: SwitchingResult, row: int = 0, first: float = 0.5, last: float = 1.0,
                   quantity: str = "V") -> EnvelopeFit:
    """Fit the decay of the upper envelope of V = ‖x‖² + ‖x̂‖² (or W = ‖x‖² + ‖ẑ‖²) along cycles.

    The envelope is the maximum of the quantity over the samples of each cycle [2kT, 2(k+1)T];
    the line is fitted to log₁₀ of those maxima against the cycle end times, over the cycles from
    the fraction ``first`` to ``last`` of the run (default the second half, as the authors' Fig. 3
    fits the second half of its envelope).

    Parameters
    ----------
    result : SwitchingResult
        A run.
    row : int, optional
        The trajectory (default 0).
    first, last : float, optional
        Fractions 0 ≤ first < last ≤ 1 of the cycles to fit.
    quantity : str, optional
        ``"V"`` (‖x‖² + ‖x̂‖²) or ``"W"`` (‖x‖² + ‖ẑ‖², the authors').

    Returns
    -------
    EnvelopeFit

    Raises
    ------
    ValueError
        If the fractions are out of order, fewer than 2 cycles are fitted, the quantity is unknown,
        or the trajectory did not run all its cycles.
    """
    if quantity not in ("V", "W"):
        raise ValueError(f"quantity must be 'V' or 'W'; got {quantity!r}")
    if not (0.0 <= first < last <= 1.0):
        raise ValueError(f"need 0 <= first < last <= 1; got first={first!r}, last={last!r}")
    if result.status[row] != "horizon":
        raise ValueError(f"trajectory {row} stopped early ({result.status[row]}): no envelope to fit")
    vals = (result.V if quantity == "V" else result.W)[row]
    n_cyc = len(result.phases) // 2
    per = vals[1:].reshape(n_cyc, -1)
    vmax = np.maximum(per.max(axis=1), np.concatenate([[vals[0]], per[:-1, -1]]))
    tc = result.t[1:].reshape(n_cyc, -1)[:, -1]
    a, b = int(math.floor(first * n_cyc)), int(math.ceil(last * n_cyc))
    if b - a < 2:
        raise ValueError(f"fewer than 2 cycles to fit ({b - a}); run more cycles")
    with np.errstate(divide="ignore"):
        lv = np.log10(vmax[a:b])
    slope, icpt = np.polyfit(tc[a:b], lv, 1)
    res = float(np.max(np.abs(lv - (icpt + slope * tc[a:b]))))
    lt = np.log10(tc[a:b])
    pw, pc = np.polyfit(lt, lv, 1)
    pres = float(np.max(np.abs(lv - (pc + pw * lt))))
    return EnvelopeFit(slope=float(slope), intercept=float(icpt), rate=float(-slope * math.log(10.0)),
                       factor_per_unit_time=float(10.0**slope), t_cycles=tc, v_max=vmax, fitted_from=a,
                       fitted_to=b, residual_max=res, power_exponent=float(pw), power_residual_max=pres)


def is_norm_output_problem(problem: Problem) -> bool:
    """Whether ``problem`` is a planar plant with the norm output embedded as z = (x₁, x₂, ‖x‖²/2)
    and its target at the unobservable point x = 0, u* = 0.

    That is the setting of the switching design (the built-in ``oscillator`` and
    :func:`~designkit.problems.oscillator.norm_output_problem`): two reduced states, one output,
    the coordinates (x₁, x₂, (x₁² + x₂²)/2) read by the feedback on (ẑ₁, ẑ₂), and the target
    z* = 0 at u* = 0 (a target elsewhere, reached with u* ≠ 0, is observable: not this design's case).

    Parameters
    ----------
    problem : Problem
        Any problem.

    Returns
    -------
    bool
    """
    red, coords = problem.reduced, problem.coordinates
    if (red is None or coords is None or len(red.states) != 2 or problem.system.n != 3
            or problem.system.p != 1):
        return False
    if problem.u_target != 0.0 or np.any(problem.z_target != 0.0):
        return False
    x1, x2 = red.states
    want = [x1, x2, (x1**2 + x2**2) / 2]
    i, j = problem.feedback_indices
    try:
        got = [coords[i], coords[j], coords[3 - i - j]]
    except (IndexError, TypeError):
        return False
    return all((g - w).expand() == 0 for g, w in zip(got, want, strict=True)) and bool(
        np.all(np.abs(problem.system.C[0] - np.eye(3)[3 - i - j]) == 0))


def unit_disc_pairs(n: int, radius: float = 1.0, seed: int = 15) -> tuple[np.ndarray, np.ndarray]:
    """n pairs (x(0), x̂(0)) drawn independently and uniformly in the disc ‖·‖ ≤ radius (seeded).

    Parameters
    ----------
    n : int
        Number of pairs (≥ 1).
    radius : float, optional
        The disc's radius (default 1).
    seed : int, optional
        The generator's seed (numpy ``default_rng``).

    Returns
    -------
    (ndarray, ndarray)
        x(0) and x̂(0), each (n, 2).

    Raises
    ------
    ValueError
        If n < 1 or the radius is not positive and finite.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n must be a positive integer; got n={n!r}")
    R = _pos(radius, "radius")
    rng = np.random.default_rng(int(seed))
    out = []
    for _ in range(2):
        r = R * np.sqrt(rng.random(n))
        th = 2.0 * np.pi * rng.random(n)
        out.append(np.stack([r * np.cos(th), r * np.sin(th)], axis=1))
    return out[0], out[1]


@dataclass(frozen=True, eq=False)
class SwitchingStudy:
    """The switching design run from the authors' state and from a stated random set.

    Attributes
    ----------
    design : SwitchingDesign
        The design.
    authors : SwitchingResult
        From x(0) = (1, 0), x̂(0) = (√2/2, √2/2) (same level set: zero initial output error).
    authors_fit : EnvelopeFit
        The envelope fit of V over the second half of the authors' run.
    authors_fit_W : EnvelopeFit
        The same for the authors' quantity W = ‖x‖² + ‖ẑ‖².
    random : SwitchingResult
        From the random set.
    set_description : str
        The stated set of initial states.
    summary : dict
        The numbers the report and the CLI print (JSON-ready).
    """

    design: SwitchingDesign
    authors: SwitchingResult
    authors_fit: EnvelopeFit
    authors_fit_W: EnvelopeFit
    random: SwitchingResult
    set_description: str
    summary: dict[str, Any]


def switching_study(design: SwitchingDesign, n_cycles: int = 1000, n_random: int = 256,
                    random_cycles: int = 400, radius: float = 1.0, seed: int = 15,
                    engine: str = "auto") -> SwitchingStudy:
    """Run the design from the authors' state and from ``n_random`` random states; summarize.

    The random set: x(0) and x̂(0) independent and uniform in the disc of ``radius`` (ẑ's output
    state starts at the measured y(0), as after every reset).  Per trajectory the summary records
    whether it ran all cycles, the ratio of the largest cycle maximum of V = ‖x‖² + ‖x̂‖² over the
    last quarter of the cycles to that over the second quarter (< 1: the envelope still
    decreases), ‖ε‖ at the end against ‖ε(0)‖, and the largest ‖u‖ (against u_max: saturation).
    Over the set, the largest cycle maximum per cycle (the set's worst-case envelope) is fitted
    by a power law c t^p and an exponential over its second half.

    Parameters
    ----------
    design : SwitchingDesign
        The design.
    n_cycles : int, optional
        Cycles of the authors' run (default 1000, as the authors' Fig. 1–3).
    n_random : int, optional
        Size of the random set (default 256).
    random_cycles : int, optional
        Cycles of the random runs (default 400).
    radius : float, optional
        Radius of the discs of x(0) and x̂(0) (default 1).
    seed : int, optional
        Seed of the random set.
    engine : str, optional
        ``"auto"``, ``"compiled"`` or ``"numpy"``.

    Returns
    -------
    SwitchingStudy

    Raises
    ------
    ValueError
        If an argument is out of range.
    """
    a = math.sqrt(2.0) / 2.0
    au = simulate_switching(design, [[1.0, 0.0]], [[a, a]], n_cycles, samples_per_phase=16,
                            engine=engine)
    fit = envelope_decay(au, first=0.5, last=1.0)
    fitW = envelope_decay(au, first=0.5, last=1.0, quantity="W")
    x0, xh0 = unit_disc_pairs(n_random, radius, seed)
    rr = simulate_switching(design, x0, xh0, random_cycles, samples_per_phase=8, engine=engine)
    V = rr.V
    per = V[:, 1:].reshape(n_random, random_cycles, -1).max(axis=2)
    q = max(1, random_cycles // 4)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.nanmax(per[:, 3 * q:], axis=1) / np.nanmax(per[:, q:2 * q], axis=1)
    ran = rr.status == "horizon"
    e = rr.eps_norm
    eps_ok = e[:, -1] <= e[:, 0] * (1 + 1e-9) + 1e-12
    worst = np.nanmax(per[ran], axis=0) if ran.any() else np.full(random_cycles, np.nan)
    tc = rr.t[1:].reshape(random_cycles, -1)[:, -1]
    h = random_cycles // 2
    if ran.any() and np.all(worst[h:] > 0):
        pw = float(np.polyfit(np.log10(tc[h:]), np.log10(worst[h:]), 1)[0])
        sl = float(np.polyfit(tc[h:], np.log10(worst[h:]), 1)[0])
    else:
        pw = sl = math.nan
    um = design.problem.system.u_max
    desc = (f"x(0) and x̂(0) independent, uniform in the disc of radius {radius:g} (seed {seed}, "
            f"{n_random} pairs), ẑ's output state = y(0); {random_cycles} cycles of "
            f"2T = {2 * design.T:.6g}")
    summary = {
        "design": design.to_dict(),
        "authors": {
            "x0": [1.0, 0.0], "xhat0": [a, a], "n_cycles": n_cycles, "t_final": float(au.t[-1]),
            "status": str(au.status[0]), "V0": float(au.V[0, 0]), "V_final": float(au.V[0, -1]),
            "V_max_last_cycle": float(fit.v_max[-1]), "eps0": float(au.eps_norm[0, 0]),
            "eps_final": float(au.eps_norm[0, -1]), "max_abs_u": au.max_abs_u,
            "fit_V": fit.to_dict(), "fit_W": fitW.to_dict(),
        },
        "random": {
            "set": desc, "n": n_random, "n_cycles": random_cycles, "t_final": float(rr.t[-1]),
            "counts": {str(k): int(v)
                       for k, v in zip(*np.unique(rr.status, return_counts=True), strict=True)},
            "fraction_envelope_decreasing": float(np.mean(ran & (ratio < 1.0))),
            "ratio_last_to_second_quarter": {"median": float(np.nanmedian(ratio)),
                                             "max": float(np.nanmax(ratio))},
            "fraction_eps_not_increased": float(np.mean(eps_ok)),
            "eps_final": {"median": float(np.nanmedian(e[:, -1])), "max": float(np.nanmax(e[:, -1]))},
            "V_max_last_cycle": {"median": float(np.nanmedian(per[:, -1])),
                                 "max": float(np.nanmax(per[:, -1]))},
            "max_abs_u": rr.max_abs_u, "saturation_reached": bool(rr.max_abs_u >= um * (1 - 1e-12)),
            "worst_envelope": {"by_quarter": [float(np.nanmax(worst[k * q:(k + 1) * q]))
                                              for k in range(4)],
                               "power_exponent_second_half": float(pw),
                               "log10_slope_second_half": float(sl)},
        },
    }
    return SwitchingStudy(design=design, authors=au, authors_fit=fit, authors_fit_W=fitW, random=rr,
                          set_description=desc, summary=summary)
