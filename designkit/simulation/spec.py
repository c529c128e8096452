"""The closed loop as data: which vector field the integrators integrate, and with what options.

Coupled mode — the loop (7) of the paper, for any :class:`~designkit.systems.StateAffineSystem`
with a feedback u = u(ẑ_i, ẑ_j) (``problem.feedback_indices``):

    ż = A z + u (B z + b_u) + b,                                       (5)
    dẑ/dt = A ẑ + u (B ẑ + b_u) + b − K (C ẑ − s),   s = C z + β + w(t), (6)/(7)
    θ̇ = u,                                                             (1)

with the gain K(α) = K₀ + α K₁ of a :class:`~designkit.observers.ConstantGainObserver` (the
paper's family K = (αI + A')C' is :meth:`~designkit.observers.ConstantGainObserver.paper`, K₀ = A'C'
and K₁ = C', so K' = (α, 2, 0) for the drone; a fixed K is K₀ = K, K₁ = 0), a constant output
bias β and a zero-order-hold measurement noise w(t) (seeded, standard deviation σ, a new sample
every ``noise_dt``).  The integrated state is
Y = (z, ẑ, θ) ∈ ℝ^{2n+1}; θ is the integral of the input (the heading of the drone, used to
rebuild the original-frame trajectory by the inverse of the rotation (3)).

Feedback mode — the state-feedback loop (9) with ẑ(0) = z(0): since ε = ẑ − z obeys
ε̇ = (A + uB − KC) ε, ε ≡ 0 exactly and the loop reduces to ż = A z + u(z_i, z_j) B z + b,
θ̇ = u; the integrated state is Y = (z, θ) ∈ ℝ^{n+1} (half the work, and ε = 0 exactly, not
approximately).

The gain is *data* of the loop, not of its compiled code: :class:`LoopSpec` carries K₀ and K₁ from
the observer object, both integrators evaluate K₀ + α K₁ per trajectory, and the generated kernel
reads them from an array argument (one compiled kernel for every α and every constant gain).

Kalman-like mode — the coupled loop with the observer (K1)–(K2) of
:class:`~designkit.observers.KalmanLikeObserver` instead of (6): the gain S⁻¹C' is a state, and
the integrated state is Y = (z, ẑ, S, θ) ∈ ℝ^{2n + n(n+1)/2 + 1}, S by its upper-triangle entries
row-major (see :mod:`designkit.observers.kalman` for why S and not S⁻¹); θ of (K2) is the data
``kp = (θ,)`` of the kernel, so one compiled kernel serves every θ and S(0).

:class:`Options` is the integration and event configuration of one run, validated once by
:meth:`Options.build`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ClosedLoop, ConstantGainObserver, Observer
from designkit.observers.kalman import KalmanLikeObserver, n_sym
from designkit.systems import Problem

__all__ = [
    "LoopSpec",
    "Options",
    "STATUS_NAMES",
    "MODES",
    "DEFAULT_RTOL",
    "DEFAULT_ATOL",
    "H_MIN_REL",
    "build_spec",
    "loop_spec",
    "constant_gain",
]

#: status codes shared by the numpy and compiled integrators.
STATUS_NAMES = (
    "running",  # 0, never returned
    "horizon",  # 1: reached t_final without entering the target neighbourhood
    "converged",  # 2: entered the target neighbourhood (stopped there, or ran on to t_final)
    "left_box",  # 3: some |z_i| or |ẑ_i| exceeded the bounding box
    "non_finite",  # 4: the vector field produced NaN or inf
    "max_steps",  # 5: step budget exhausted before t_final
    "step_too_small",  # 6: the step-size controller asked for a step below h_min
)

#: the two closed loops: ``"coupled"`` (7), ``"feedback"`` (9).
MODES = ("coupled", "feedback")

#: default tolerances: ≤ 1e-6 final-state error at T = 100 against DOP853 at 1e-12 (tests,
#: benchmarks/simulate.py); see the module docstring of numpy_path for the controllers.  The
#: accuracy contract is absolute, so the control is absolute too: a relative part rtol·|y| lets
#: the large early |z₁| = x̃² + ỹ² (up to ≈ 200) take steps whose absolute local error is then
#: carried to the end; the tiny rtol only keeps the request above round-off for huge states.
#: The absolute tolerance is per method, chosen by ``benchmarks/simulate.py --study 200 --seed 777``
#: (the paper's state and 200 random states per α ∈ {0.5, 3, 30}, Hairer's starting step): DOPRI5
#: at 1e-8 has worst final-state errors 2.8e-7 / 2.9e-7 / 2.8e-7 (3.5× margin); DOP853 at 1e-8 has
#: 4.9e-7 / 4.9e-7 / 3.5e-7 (2×), at 5e-9 1.7e-7 / 1.8e-7 / 1.3e-7 (5.5× margin) for 8 % more steps.
DEFAULT_RTOL = 1e-12
DEFAULT_ATOL: dict[str, float] = {"dop853": 5e-9, "dopri5": 1e-8}

#: the smallest step, relative to max(1, t_final): below it the controller gives up with
#: ``step_too_small`` (a step of 1e-12·T no longer advances t in double precision by much more
#: than the round-off of t itself).
H_MIN_REL = 1e-12


def _pos(value: Any, name: str, allow_zero: bool = False) -> float:
    """``value`` as a positive (or non-negative) finite float, else a ValueError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number; got {value!r}") from exc
    if not math.isfinite(v) or (v < 0 if allow_zero else v <= 0):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a {kind} finite number; got {name}={value!r}")
    return v


@dataclass(frozen=True, eq=False)
class LoopSpec:
    """The closed loop to integrate (see the module docstring for the equations).

    Built by :func:`build_spec` or :func:`loop_spec`, never by hand: the matrices are copies of the
    problem's system (5) and K₀, K₁ are the observer's.

    Attributes
    ----------
    problem : Problem
        The problem (system, target, feedback coordinates).
    law : FeedbackLaw
        The feedback u = λ(ẑ_i, ẑ_j).
    mode : str
        ``"coupled"`` (loop (7)) or ``"feedback"`` (loop (9), ε ≡ 0).
    A, B, b, C : ndarray
        The system (5): (n, n), (n, n), (n,), (p, n).
    b_u : ndarray
        The input vector b_u of (5), (n,) (zero for the paper's systems).
    K0, K1 : ndarray
        The observer's gain family K(α) = K₀ + α K₁, (n, p) each.
    fi : (int, int)
        ``problem.feedback_indices``: the coordinates (i, j) of ẑ the law reads.
    target : ndarray
        The feedback target (2,) in those coordinates ((0, −r) for the drone).
    observer : ConstantGainObserver or KalmanLikeObserver
        The observer (6) the gain comes from, or the Kalman-like observer (K1)–(K2) (then K₀ = K₁ = 0
        and S is integrated), or an input-affine observer when ``gain_in_u``.
    gain_in_u : bool
        The gain is K(u) = K₀ + u K₁ with u the applied input
        (:class:`~designkit.observers.input_affine.InputAffineObserver`) instead of K₀ + α K₁.
    law_reads_output : bool
        The law's kernel source is ``def law_u(xt, yt, p, s)`` and its numpy view
        ``law.with_output(xt, yt, s)``: it also reads the measured first output
        s = C₁ z + β₁ + w₁(t) (the switching design's observation input reads y).
    """

    problem: Problem
    law: FeedbackLaw
    mode: str  # "coupled" | "feedback"
    A: np.ndarray
    B: np.ndarray
    b: np.ndarray
    C: np.ndarray
    K0: np.ndarray  # (n, p)
    K1: np.ndarray  # (n, p)
    fi: tuple[int, int]
    target: np.ndarray  # (2,) the feedback target (0, −r) for the drone
    observer: ConstantGainObserver | KalmanLikeObserver
    b_u: np.ndarray | None = None
    gain_in_u: bool = False
    law_reads_output: bool = False

    def __post_init__(self) -> None:
        if self.b_u is None:
            object.__setattr__(self, "b_u", np.zeros(self.A.shape[0]))

    @property
    def n(self) -> int:
        """Dimension n of the state z of (5)."""
        return self.A.shape[0]

    @property
    def p(self) -> int:
        """Number p of outputs s = C z."""
        return self.C.shape[0]

    @property
    def kalman(self) -> bool:
        """Whether the observer is the Kalman-like (K1)–(K2) (S integrated next to z, ẑ)."""
        return isinstance(self.observer, KalmanLikeObserver)

    @property
    def n_extra(self) -> int:
        """Observer states beyond ẑ: n(n+1)/2 entries of S (Kalman-like), else 0."""
        return n_sym(self.n) if (self.kalman and self.mode == "coupled") else 0

    @property
    def ns(self) -> int:
        """Number of integrated states: 2n + 1 (coupled), + n(n+1)/2 (Kalman-like), or n + 1 (feedback)."""
        return (2 * self.n + self.n_extra + 1) if self.mode == "coupled" else (self.n + 1)

    @property
    def n_controlled(self) -> int:
        """States in the error norm: z, ẑ (and S) (coupled) or z (feedback); θ is a quadrature of u."""
        return (2 * self.n + self.n_extra) if self.mode == "coupled" else self.n

    @property
    def kernel_data(self) -> np.ndarray:
        """The observer's data array ``kp`` of the integrators: (K₀, K₁) flattened row-major, or (θ,)."""
        if self.kalman:
            return np.array([self.observer.theta], dtype=float)
        return np.concatenate([self.K0.reshape(-1), self.K1.reshape(-1)]).astype(float)

    @property
    def law_indices(self) -> tuple[int, int]:
        """Indices into Y of the two coordinates the law reads."""
        off = self.n if self.mode == "coupled" else 0
        return (off + self.fi[0], off + self.fi[1])

    def gain(self, alpha: float) -> np.ndarray:
        """The observer's gain K(α) = K₀ + α K₁ (6); a gain that does not depend on α is K₀ for any α.

        Parameters
        ----------
        alpha : float
            The tuning parameter α > 0 (ignored, and may be 0, when K₁ = 0).

        Returns
        -------
        ndarray
            K(α), shape (n, p).

        Raises
        ------
        ValueError
            If K depends on α and ``alpha`` is not positive and finite.
        """
        if self.kalman:
            raise ValueError("a Kalman-like observer has no constant gain K(α)")
        return self.observer.at(alpha) if self.observer.depends_on_alpha else self.observer.K0


@dataclass(frozen=True)
class Options:
    """Integration and event options of one run (build them with :meth:`Options.build`).

    Attributes
    ----------
    t_final : float
        Horizon T > 0.
    rtol, atol : float
        Tolerances of the error norm on (z, ẑ).
    h0 : float or None
        Starting step; None: Hairer's starting step per trajectory.
    h_min : float
        Smallest step, :data:`H_MIN_REL` · max(1, T).
    max_steps : int
        Accepted-step budget per trajectory.
    box : float
        Bounding box: the run stops ``left_box`` when some |z_k| or |ẑ_k| exceeds it.
    target_tol, eps_tol : float
        The target event: distance of (ẑ_i, ẑ_j) to the target ≤ ``target_tol`` and ‖ε‖ ≤ ``eps_tol``.
    stop_on_target : bool
        Stop a trajectory at the target event.
    noise_sigma : float
        Standard deviation σ ≥ 0 of the measurement noise w(t).
    bias : ndarray
        The output bias β, shape (p,).
    seed : int
        Seed of the counter-based noise (:mod:`designkit.simulation.noise`).
    noise_dt : float
        Hold time of one noise sample.
    t_eval : ndarray or None
        Sample grid of the dense output.
    method : str
        ``"dopri5"`` or ``"dop853"`` (a key of :data:`designkit.simulation.tableau.METHODS`).
    """

    t_final: float
    rtol: float
    atol: float
    h0: float | None  # None: Hairer's starting step per trajectory
    h_min: float
    max_steps: int
    box: float
    target_tol: float
    eps_tol: float
    stop_on_target: bool
    noise_sigma: float
    bias: np.ndarray  # (p,)
    seed: int
    noise_dt: float
    t_eval: np.ndarray | None
    method: str = "dopri5"

    @property
    def noisy(self) -> bool:
        """Whether the measurement carries noise (σ > 0)."""
        return self.noise_sigma > 0.0

    @classmethod
    def build(
        cls,
        *,
        p: int,
        t_final: Any,
        rtol: Any = DEFAULT_RTOL,
        atol: Any = None,
        h0: Any = None,
        max_steps: Any = 1_000_000,
        box: Any = 1e4,
        target_tol: Any = 0.05,
        eps_tol: Any = 0.05,
        stop_on_target: bool = True,
        noise_sigma: Any = 0.0,
        bias: Any = 0.0,
        seed: Any = 0,
        noise_dt: Any = 0.01,
        t_eval: Any = None,
        method: str = "dopri5",
    ) -> Options:
        """Validated options of one run; every bad value is a one-line ValueError naming it.

        Parameters
        ----------
        p : int
            Number of outputs of the system (the length of ``bias``).
        t_final : float
            Horizon T > 0.
        rtol : float
            Relative tolerance > 0.
        atol : float or None
            Absolute tolerance > 0; None: the method's :data:`DEFAULT_ATOL`.
        h0 : float or None
            Starting step > 0; None: Hairer's starting step per trajectory.
        max_steps : int
            Positive step budget.
        box : float
            Bounding box > 0.
        target_tol : float
            Radius > 0 of the target neighbourhood.
        eps_tol : float
            Bound > 0 on ‖ε‖ = ‖ẑ − z‖ in the target event.
        stop_on_target : bool
            Stop at the target event.
        noise_sigma : float
            σ ≥ 0 of the measurement noise.
        bias : float or (p,) array_like
            The output bias β (one number for every output, or one per output).
        seed : int
            Seed of the noise.
        noise_dt : float
            Hold time > 0 of one noise sample.
        t_eval : (m,) array_like or None
            Sorted sample times in [0, T].
        method : str
            ``"dopri5"`` or ``"dop853"``.

        Returns
        -------
        Options

        Raises
        ------
        ValueError
            If a value is out of range, of the wrong shape or not a number.
        """
        if method not in DEFAULT_ATOL:
            raise ValueError(f"method must be one of {sorted(DEFAULT_ATOL)}; got {method!r}")
        tf = _pos(t_final, "t_final")
        b = np.array(0.0 if bias is None else bias, dtype=float)
        if b.ndim == 0:
            b = np.full(p, float(b))
        if b.shape != (p,) or not np.all(np.isfinite(b)):
            raise ValueError(f"bias must be a finite number or one per output ({p}); got {bias!r}")
        te = None
        if t_eval is not None:
            te = np.array(t_eval, dtype=float).reshape(-1)
            if te.size == 0 or not np.all(np.isfinite(te)):
                raise ValueError("t_eval must be a non-empty array of finite times")
            if np.any(np.diff(te) < 0) or te[0] < 0 or te[-1] > tf * (1 + 1e-12):
                raise ValueError(f"t_eval must be sorted within [0, t_final={tf:g}]")
        try:
            ms = int(max_steps)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"max_steps must be a positive integer; got {max_steps!r}") from exc
        if ms <= 0:
            raise ValueError(f"max_steps must be a positive integer; got {max_steps!r}")
        try:
            sd = int(seed)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"seed must be an integer; got {seed!r}") from exc
        return cls(
            t_final=tf,
            rtol=_pos(rtol, "rtol"),
            atol=_pos(DEFAULT_ATOL[method] if atol is None else atol, "atol"),
            h0=None if h0 is None else _pos(h0, "h0"),
            h_min=H_MIN_REL * max(1.0, tf),
            max_steps=ms,
            box=_pos(box, "box"),
            target_tol=_pos(target_tol, "target_tol"),
            eps_tol=_pos(eps_tol, "eps_tol"),
            stop_on_target=bool(stop_on_target),
            noise_sigma=_pos(noise_sigma, "noise_sigma", allow_zero=True),
            bias=b,
            seed=sd,
            noise_dt=_pos(noise_dt, "noise_dt"),
            t_eval=te,
            method=method,
        )


def constant_gain(problem: Problem, K: Any = None, observer: Observer | None = None) -> ConstantGainObserver:
    """The observer (6) of a run: ``observer`` as given, a fixed ``K``, or the paper's family.

    Parameters
    ----------
    problem : Problem
        The problem whose system (5) is observed.
    K : (n, p) array_like or None
        A fixed gain (:meth:`~designkit.observers.ConstantGainObserver.fixed`).
    observer : Observer or None
        An observer object; the simulator integrates constant-gain observers (6).

    Returns
    -------
    ConstantGainObserver
        ``observer``, or ``ConstantGainObserver.fixed(system, K)``, or (both None)
        ``ConstantGainObserver.paper(system)``, K(α) = (αI + A')C'.

    Raises
    ------
    ValueError
        If both ``K`` and ``observer`` are given, the observer is not a constant-gain one or
        observes another system, or ``K`` has the wrong shape or a non-finite entry.
    """
    sysm = problem.system
    if observer is None:
        if K is None:
            return ConstantGainObserver.paper(sysm)
        return ConstantGainObserver.fixed(sysm, K)
    if K is not None:
        raise ValueError("give either a fixed gain K or an observer, not both")
    if not isinstance(observer, ConstantGainObserver):
        kind = getattr(observer, "kind", type(observer).__name__)
        raise ValueError(
            f"observer must be a ConstantGainObserver (6) for the simulator; got a {kind!r} observer"
        )
    if observer.system is not sysm:
        raise ValueError("observer observes another system than the problem's")
    return observer


def build_spec(
    problem: Problem,
    law: FeedbackLaw,
    mode: str,
    K: np.ndarray | None = None,
    *,
    observer: Observer | None = None,
) -> LoopSpec:
    """Assemble the loop (7) or (9) of ``problem`` under ``law`` with the observer's gain.

    Parameters
    ----------
    problem : Problem
        The problem; ``problem.feedback_indices`` names the two coordinates the law reads.
    law : FeedbackLaw
        The feedback λ; its u_max must be the problem's.
    mode : str
        ``"coupled"`` (7) or ``"feedback"`` (9).
    K : (n, p) array_like or None
        A fixed gain; None (and no ``observer``): the paper's family K(α) = (αI + A')C'.
    observer : Observer or None
        The observer (6) whose K₀, K₁ the loop carries (see :func:`constant_gain`), or a
        :class:`~designkit.observers.KalmanLikeObserver` (coupled mode only).

    Returns
    -------
    LoopSpec

    Raises
    ------
    ValueError
        If an argument has the wrong type or shape, the law's u_max differs from the problem's or
        its u_min lies below the problem's, the mode is unknown, or both ``K`` and ``observer``
        are given.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a designkit FeedbackLaw; got {type(law).__name__}")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}; got {mode!r}")
    sysm = problem.system
    if len(problem.feedback_indices) != 2:
        raise ValueError(
            "problem.feedback_indices must name the two coordinates a FeedbackLaw u(x̃, ỹ) reads; "
            f"got {problem.feedback_indices}"
        )
    if not math.isclose(law.u_max, sysm.u_max, rel_tol=1e-12):
        raise ValueError(f"law.u_max = {law.u_max:g} differs from the problem's u_max = {sysm.u_max:g}")
    if law.u_min < sysm.u_min - 1e-12 * max(1.0, abs(sysm.u_min)):
        raise ValueError(f"law.u_min = {law.u_min:g} is below the problem's u_min = {sysm.u_min:g}: the "
                         f"law's inputs [{law.u_min:g}, {law.u_max:g}] leave the input bounds")
    if isinstance(observer, KalmanLikeObserver):
        if K is not None:
            raise ValueError("give either a fixed gain K or an observer, not both")
        if observer.system is not sysm:
            raise ValueError("observer observes another system than the problem's")
        obs: ConstantGainObserver | KalmanLikeObserver = observer
        k0 = k1 = np.zeros((sysm.n, sysm.p))
    else:
        obs = constant_gain(problem, K, observer)
        k0, k1 = obs.K0, obs.K1
    return LoopSpec(
        problem=problem,
        law=law,
        mode=mode,
        A=np.array(sysm.A, float),
        B=np.array(sysm.B, float),
        b=np.array(sysm.b, float),
        C=np.array(sysm.C, float),
        K0=np.array(k0, float),
        K1=np.array(k1, float),
        fi=(int(problem.feedback_indices[0]), int(problem.feedback_indices[1])),
        target=np.array(problem.feedback_target, float),
        observer=obs,
        b_u=np.array(sysm.b_u, float),
    )


def loop_spec(loop: ClosedLoop, mode: str = "coupled") -> LoopSpec:
    """The :class:`LoopSpec` of a :class:`~designkit.observers.ClosedLoop` (its problem, law, observer).

    Parameters
    ----------
    loop : ClosedLoop
        The coupled loop (7); its α is not part of the spec (the integrators take α per trajectory).
    mode : str
        ``"coupled"`` (7) or ``"feedback"`` (9).

    Returns
    -------
    LoopSpec

    Raises
    ------
    ValueError
        If ``loop`` is not a ClosedLoop or its observer is not a constant-gain one.
    """
    if not isinstance(loop, ClosedLoop):
        raise ValueError(f"loop must be a designkit ClosedLoop; got {type(loop).__name__}")
    return build_spec(loop.problem, loop.law, mode, observer=loop.observer)
