"""Public simulation API: :func:`simulate`, :func:`simulate_batch`, :func:`simulate_feedback_batch`.

All three integrate a closed loop of :mod:`designkit.simulation.spec` with an embedded Dormand–Prince
pair — DOP853 (order 8) or DOPRI5 (order 5), see :func:`choose_method` — one step size per
trajectory (a hard trajectory does not slow the others down), through
the compiled kernel of :mod:`designkit.simulation.kernel` when the law has a ``kernel_source``
and through the law's numpy view otherwise (with a one-line warning).

Initial states.  The plant state z(0) must lie on the invariant manifold of the embedding (for the
drone 𝒵 = {z₁ = z₂² + z₃²}, Section 2.2): the plant *is* the drone only there.  An initial z(0)
off the manifold is an error (``ValueError`` naming ``z0`` with the largest residual), never
silently projected: use :func:`z_from_reduced` to build z(0) from moving-frame coordinates, or
pass ``x0 = (x, y, θ)`` to :func:`simulate`.  The observer ẑ(0) is arbitrary in ℝⁿ.

Events (checked at every accepted step, and at t = 0):

* ``converged`` — (ẑ_i, ẑ_j) within ``target_tol`` of ``problem.feedback_target`` (Euclidean)
  *and* ‖ε‖ = ‖ẑ − z‖ ≤ ``eps_tol``.  ``time_to_target`` is the crossing time: on the first
  accepted step that ends inside, the root of g = max(dist − target_tol, ‖ε‖ − eps_tol) in the
  step is found on the method's continuous extension (order 7 / 4; bracketing at θ = i/8, then Illinois
  regula falsi to |Δθ| ≤ 1e-13), so it is as accurate as the solution itself.  With
  ``stop_on_target=True`` (default) the trajectory stops there (``t_end`` = ``time_to_target``
  and the final state is the dense-output state at the crossing); otherwise it runs on to
  ``t_final`` and keeps the status ``converged``.
* ``horizon`` — reached ``t_final`` without entering the neighbourhood.
* ``left_box`` — some |z_k| or |ẑ_k| exceeded ``box``.
* ``non_finite`` — the vector field produced NaN/inf.
* ``max_steps`` / ``step_too_small`` — the step controller gave up.
"""

from __future__ import annotations

import ast
import math
import warnings
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ClosedLoop, Observer
from designkit.observers.kalman import sym_to_vec, vec_to_sym
from designkit.simulation.kernel import integrate_compiled
from designkit.simulation.numpy_path import integrate_numpy
from designkit.simulation.spec import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    STATUS_NAMES,
    LoopSpec,
    Options,
    _pos,
    build_spec,
    loop_spec,
)
from designkit.systems import Problem

__all__ = [
    "Trajectory",
    "BatchResult",
    "simulate",
    "simulate_batch",
    "simulate_feedback_batch",
    "simulate_loop",
    "z_from_reduced",
    "planar_frame",
    "DEFAULT_RTOL",
    "DEFAULT_ATOL",
    "AUTO_STIFF_RADIUS",
    "choose_method",
    "error_radius",
    "FEEDBACK_EPS_TOL",
]

# DEFAULT_RTOL and DEFAULT_ATOL (with the study that chose them) live in simulation/spec.py.

#: ``method="auto"`` integrates with DOP853 unless the frozen observer-error dynamics of (7) has a
#: spectral radius above this (1/time), and then with DOPRI5.  Why: DOP853 takes 3.4× fewer steps
#: than DOPRI5 where accuracy bounds the step, but costs ≈ 1.9× per step; where the fast error mode
#: λ ≈ −α bounds it instead (stability boundaries ≈ −6.1 and −3.3 for 12 and 6 stages), DOP853
#: rejects steps at its boundary and loses.  Measured on the drone, paper's law, N = 10⁴, T = 100
#: (``benchmarks/simulate.py --method-sweep 0.5,1,2,3,6,10,15,20,25,30,50``): DOP853 is
#: 1.3–1.9× faster for α ≤ 15 (radius ≤ 14.7), even at α = 20 (19.8; 1.02×) and α = 25 (24.8;
#: 0.98×), and DOPRI5 is faster from α = 30 (29.9; 1.2×) on.
AUTO_STIFF_RADIUS = 24.0

#: the ε-bound of the target event in the state-feedback loop (9), where ε ≡ 0: any positive value
#: makes the ε condition vacuous; it still clamps the event function g = max(dist − target_tol,
#: −eps_tol) used to locate the crossing, and 1.0 is the value every recorded run used.
FEEDBACK_EPS_TOL = 1.0


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Result of :func:`simulate_batch` / :func:`simulate_feedback_batch` for N trajectories.

    Attributes
    ----------
    final_z, final_zhat : (N, n)
        z and ẑ at the end of each trajectory (``t_end``): t_final, or the event time.
    final_theta : (N,)
        θ(t_end) = θ(0) + ∫ u dt.
    t_end : (N,)
    status : (N,) array of str
        One of ``"converged"``, ``"horizon"``, ``"left_box"``, ``"non_finite"``, ``"max_steps"``,
        ``"step_too_small"``.
    time_to_target : (N,)
        First time in the target neighbourhood (located inside the step on the dense output),
        NaN where never reached.
    max_eps : (N,)
        max over t = 0 and all accepted steps of ‖ε‖ = ‖ẑ − z‖ (0 in feedback mode).
    max_monitor : (N,) or None
        max over t = 0 and all accepted steps of the user monitor at (ẑ_i, ẑ_j).
    n_accepted, n_rejected, n_stiff, n_sign_changes : (N,) int
        Accepted/rejected steps, accepted steps flagged stiff (h|λ| > 3.25), sign changes of u
        between consecutive accepted steps.
    alpha : (N,)
        Observer parameter per trajectory (NaN when a fixed K was given).
    t_eval : (m,) or None; samples_z, samples_zhat : (N, m, n) or None; samples_theta : (N, m)
        Dense-output samples on the grid (NaN after a trajectory stopped).
    engine : str
        ``"compiled"`` or ``"numpy"``.
    mode : str
        ``"coupled"`` (loop (7)) or ``"feedback"`` (loop (9), ε ≡ 0).
    final_S : (N, n, n) or None; samples_S : (N, m, n, n) or None
        The Kalman-like observer's S (K2) at ``t_end`` and on the grid (None for a constant gain).
    """

    final_z: np.ndarray
    final_zhat: np.ndarray
    final_theta: np.ndarray
    t_end: np.ndarray
    status: np.ndarray
    time_to_target: np.ndarray
    max_eps: np.ndarray
    max_monitor: np.ndarray | None
    n_accepted: np.ndarray
    n_rejected: np.ndarray
    n_stiff: np.ndarray
    n_sign_changes: np.ndarray
    alpha: np.ndarray
    t_final: float
    engine: str
    mode: str
    t_eval: np.ndarray | None = None
    samples_z: np.ndarray | None = None
    samples_zhat: np.ndarray | None = None
    samples_theta: np.ndarray | None = None
    options: dict[str, Any] = field(default_factory=dict)
    final_S: np.ndarray | None = None
    samples_S: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of trajectories N."""
        return int(self.status.shape[0])

    @property
    def final_eps(self) -> np.ndarray:
        """ε = ẑ − z at ``t_end``."""
        return self.final_zhat - self.final_z

    @property
    def converged(self) -> np.ndarray:
        """Boolean mask of the trajectories with status ``converged``."""
        return self.status == "converged"

    def counts(self) -> dict[str, int]:
        """Number of trajectories per status."""
        vals, cnt = np.unique(self.status, return_counts=True)
        return {str(v): int(c) for v, c in zip(vals, cnt, strict=True)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary and per-trajectory arrays."""
        d = {
            "status": self.status.tolist(),
            "final_z": self.final_z.tolist(),
            "final_zhat": self.final_zhat.tolist(),
            "t_end": self.t_end.tolist(),
            "time_to_target": [None if not math.isfinite(v) else float(v) for v in self.time_to_target],
            "max_eps": self.max_eps.tolist(),
            "n_accepted": self.n_accepted.tolist(),
            "counts": self.counts(),
            "engine": self.engine,
            "mode": self.mode,
            "t_final": self.t_final,
        }
        if self.max_monitor is not None:
            d["max_monitor"] = self.max_monitor.tolist()
        return d


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One trajectory of the loop (7) sampled on a time grid (dense output; DOPRI5 under method="auto").

    ``t`` (m,), ``z``/``zhat``/``eps`` (m, n), ``u`` (m,) = u(ẑ_i, ẑ_j) at the samples, ``theta``
    (m,) the integral of u (the drone heading), ``s`` (m, p) the output C z (ρ² for the drone),
    and for problems with a planar original model (the drone): ``x``, ``y`` (m,) from the inverse
    rotation (3), (x, y)' = R(θ)'(x̃, ỹ)', and ``xhat``, ``yhat`` (m,) the observer's estimate
    placed with the same θ.  ``u_zero_times`` are the sign changes of u located by linear
    interpolation between samples.  Samples stop at ``t_end``.  With a Kalman-like observer, ``S``
    (m, n, n) is its matrix S(t) of (K2) at the samples (None otherwise).
    """

    t: np.ndarray
    z: np.ndarray
    zhat: np.ndarray
    u: np.ndarray
    theta: np.ndarray
    s: np.ndarray
    status: str
    t_end: float
    time_to_target: float | None
    max_eps: float
    n_sign_changes: int
    n_accepted: int
    n_rejected: int
    n_stiff: int
    alpha: float
    x: np.ndarray | None = None
    y: np.ndarray | None = None
    xhat: np.ndarray | None = None
    yhat: np.ndarray | None = None
    engine: str = "compiled"
    method: str = "dop853"
    S: np.ndarray | None = None

    @property
    def eps(self) -> np.ndarray:
        """ε = ẑ − z at the samples."""
        return self.zhat - self.z

    @property
    def final_z(self) -> np.ndarray:
        return self.z[-1]

    @property
    def final_zhat(self) -> np.ndarray:
        return self.zhat[-1]

    @property
    def u_zero_times(self) -> np.ndarray:
        """Times where u changes sign (linear interpolation between consecutive samples)."""
        u = self.u
        sg = np.sign(u)
        i = np.nonzero((sg[:-1] * sg[1:]) < 0)[0]
        if i.size == 0:
            return np.zeros(0)
        return self.t[i] - u[i] * (self.t[i + 1] - self.t[i]) / (u[i + 1] - u[i])

    def to_dict(self) -> dict[str, Any]:
        """The JSON summary of the CLI (keys status, t_final, final_z, final_zhat, max_eps, …)."""
        return {
            "status": self.status,
            "t_final": float(self.t_end),
            "final_z": self.final_z.tolist(),
            "final_zhat": self.final_zhat.tolist(),
            "max_eps": float(self.max_eps),
            "time_to_target": self.time_to_target,
            "n_sign_changes": int(self.n_sign_changes),
            "method": self.method,
            "n_accepted": int(self.n_accepted),
            "alpha": self.alpha,
        }


# ---------------------------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------------------------


def _states(value: Any, name: str, n: int) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (N, {n}); got {value!r}") from exc
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ValueError(f"{name} must have shape (N, {n}); got shape {np.shape(value)}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty: need at least one initial state")
    bad = ~np.all(np.isfinite(arr), axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"{name} has non-finite entries (row {k}: {arr[k].tolist()})")
    return arr


_DERIVED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _derived(problem: Problem, what: str, make: Any) -> Any:
    """Memo of sympy-derived helpers per Problem (lambdified relations, planar frame)."""
    d = _DERIVED.setdefault(problem, {})
    if what not in d:
        d[what] = make()
    return d[what]


def _check_manifold(problem: Problem, z0: np.ndarray, name: str = "z0") -> None:
    rel = problem.system.relations
    if not rel:
        return
    f = _derived(problem, "relations", lambda: sp.lambdify(problem.system.symbols, list(rel), "numpy"))
    vals = f(*z0.T)
    res = np.stack([np.broadcast_to(np.asarray(v, float), (z0.shape[0],)) for v in vals], axis=1)
    scale = 1.0 + np.max(z0 * z0, axis=1)
    worst = np.max(np.abs(res), axis=1) / scale
    k = int(np.argmax(worst))
    if worst[k] > 1e-9:
        raise ValueError(
            f"{name} is off the invariant manifold of the embedding ({', '.join(map(str, rel))} = 0): "
            f"row {k} = {z0[k].tolist()} has residual {np.max(np.abs(res[k])):.3g}. The plant state "
            "must satisfy the relations (not projected silently); build it with z_from_reduced or x0."
        )


def planar_frame(problem: Problem) -> tuple[int, int] | None:
    """Indices (i, j) of the moving-frame coordinates (x̃, ỹ) inside z, when the problem comes from a
    planar model (x, y, θ) with θ̇ = u reduced by the rotation (3); None otherwise.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    (int, int) or None
    """
    return _derived(problem, "planar_frame", lambda: _planar_frame(problem))


def _planar_frame(problem: Problem) -> tuple[int, int] | None:
    orig, red, coords = problem.original, problem.reduced, problem.coordinates
    if orig is None or red is None or coords is None:
        return None
    if len(orig.states) != 3 or len(red.states) != 2:
        return None
    if sp.Matrix(orig.control_field) != sp.Matrix([0, 0, 1]):
        return None
    idx = []
    for sym in red.states:
        hits = [i for i in range(coords.shape[0]) if sp.simplify(coords[i] - sym) == 0]
        if not hits:
            return None
        idx.append(hits[0])
    return (idx[0], idx[1])


def z_from_reduced(problem: Problem, w: Any) -> np.ndarray:
    """z = φ(x̃, ỹ) by the problem's embedding (drone: φ = (x̃² + ỹ², x̃, ỹ)); w of shape (N, 2).

    Parameters
    ----------
    problem : Problem
        A problem with an embedding (``reduced`` and ``coordinates``).
    w : (N, 2) array_like
        Moving-frame points (x̃, ỹ).

    Returns
    -------
    ndarray
        z, shape (N, n), on the invariant manifold.

    Raises
    ------
    ValueError
        If the problem has no embedding or ``w`` has the wrong shape.
    """
    if problem.reduced is None or problem.coordinates is None:
        raise ValueError(f"problem {problem.name!r} has no embedding z(reduced state) to build z0 from")
    m = len(problem.reduced.states)
    W = _states(w, "xt_yt0", m)
    f = _derived(
        problem, "embedding", lambda: sp.lambdify(problem.reduced.states, list(problem.coordinates), "numpy")
    )
    cols = f(*W.T)
    return np.stack([np.broadcast_to(np.asarray(c, float), (W.shape[0],)) for c in cols], axis=1)


def _alpha_vec(alpha: Any, N: int, spec: LoopSpec) -> np.ndarray:
    """α per trajectory, validated; NaN (recorded, not used) when the observer's gain has K₁ = 0."""
    fixed = not spec.observer.depends_on_alpha
    if alpha is None:
        if not fixed:
            raise ValueError("alpha is required (or give a fixed observer gain K)")
        return np.full(N, np.nan)
    a = np.array(alpha, dtype=float)
    if a.ndim == 0:
        a = np.full(N, float(a))
    if a.shape != (N,):
        raise ValueError(f"alpha must be one number or one per trajectory, shape ({N},); got {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"alpha must be positive and finite; got alpha={a.tolist()[:5]}…")
    if fixed:
        warnings.warn("a fixed gain K was given: alpha is only recorded, not used", stacklevel=3)
    return a


def error_radius(spec: LoopSpec, alpha: np.ndarray) -> float:
    """The stiffness measure of a run: the largest spectral radius of the frozen error matrix.

    ρ = max over u ∈ {u_min, 0, u_max} ∩ [u_min, u_max] of the spectral radius of
    M(u, α) = A + uB − K(α)C of (8), with K(α) the observer's gain at the largest α given (a
    gain with K₁ = 0 as it is); for the state-feedback loop (9), of A + uB.  The quantity
    :func:`choose_method` compares with :data:`AUTO_STIFF_RADIUS`.

    Parameters
    ----------
    spec : LoopSpec
        The loop (its observer gives K(α)).
    alpha : (N,) ndarray
        α per trajectory (0 where the gain does not depend on α).

    Returns
    -------
    float
        ρ (1/time).
    """
    sysm = spec.problem.system
    us = [sysm.u_min, sysm.u_max] + ([0.0] if sysm.u_min < 0.0 < sysm.u_max else [])
    if spec.mode == "coupled" and spec.kalman:
        raise ValueError("a Kalman-like observer has no frozen error matrix (its gain S⁻¹C' is a state)")
    if spec.mode == "coupled":
        amax = float(np.max(alpha)) if alpha.size else 0.0
        KC = spec.gain(amax) @ spec.C
    else:
        KC = np.zeros_like(spec.A)
    return max(float(np.max(np.abs(np.linalg.eigvals(spec.A + u * spec.B - KC)))) for u in us)


def choose_method(
    spec: LoopSpec, alpha: np.ndarray, method: str = "auto", monitor: bool = False, samples: bool = False
) -> str:
    """The integration method of a run: ``"dop853"``, ``"dopri5"``, or for ``"auto"`` the rule of
    :data:`AUTO_STIFF_RADIUS` — except that runs which look *between* the steps take DOPRI5:

    * with ``samples`` (a ``t_eval`` grid): DOP853's 7th-order continuous extension is not error
      controlled, and on its long steps through the law's transition band it is off by ≈ 2e-6
      at atol = 5e-9 (scipy's DOP853 dense output by the same, 2.0e-6; the step points 6e-10),
      where DOPRI5's samples are within 2.4e-8 (paper's state, α = 3, T = 20);
    * with a ``monitor``: it is evaluated at the accepted steps, and DOPRI5's ≈ 3× denser steps
      resolve its maximum ≈ 10× better (the error of a maximum over a grid is O(h²)).

    The radius is :func:`error_radius` (the largest α of the batch decides).

    Parameters
    ----------
    spec : LoopSpec
        The loop.
    alpha : (N,) ndarray
        α per trajectory.
    method : str
        ``"auto"``, ``"dop853"`` or ``"dopri5"``; the last two are returned as they are.
    monitor : bool
        Whether the run evaluates a monitor at the accepted steps.
    samples : bool
        Whether the run samples the dense output on a ``t_eval`` grid.

    Returns
    -------
    str
        ``"dop853"`` or ``"dopri5"``.

    Raises
    ------
    ValueError
        If ``method`` is none of the three.
    """
    if method not in ("auto", "dop853", "dopri5"):
        raise ValueError(f"method must be 'auto', 'dop853' or 'dopri5'; got {method!r}")
    if method != "auto":
        return method
    if monitor or samples:
        return "dopri5"
    if spec.mode == "coupled" and spec.kalman:
        # the gain S⁻¹C' grows without a known bound where S loses rank: no frozen radius to
        # compare, so the pair with the larger relative stability region per cost, as for stiff runs
        return "dopri5"
    return "dop853" if error_radius(spec, alpha) <= AUTO_STIFF_RADIUS else "dopri5"


def _parse_monitor(monitor: Any) -> tuple[str, np.ndarray] | None:
    if monitor is None:
        return None
    try:
        src, params = monitor
    except (TypeError, ValueError) as exc:
        raise ValueError("monitor must be a pair (source, params)") from exc
    if not isinstance(src, str):
        raise ValueError("monitor source must be a string defining def monitor(xt, yt, p)")
    try:
        tree = ast.parse(src)
    except SyntaxError as exc:
        raise ValueError(f"monitor source does not parse: {exc}") from exc
    fns = [nd for nd in tree.body if isinstance(nd, ast.FunctionDef) and nd.name == "monitor"]
    if not fns or len(fns[0].args.args) != 3:
        raise ValueError("monitor source must define def monitor(xt, yt, p) with three arguments")
    _check_monitor_source(tree)
    try:
        pa = np.array(list(params), dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ValueError("monitor params must be a sequence of finite numbers") from None
    if not np.all(np.isfinite(pa)):
        raise ValueError("monitor params must be finite numbers")
    return src, (pa if pa.size else np.zeros(1))


_MONITOR_NODES = (
    ast.Module, ast.FunctionDef, ast.arguments, ast.arg, ast.Return, ast.Assign, ast.AugAssign,
    ast.If, ast.IfExp, ast.Compare, ast.BoolOp, ast.BinOp, ast.UnaryOp, ast.Name, ast.Load, ast.Store,
    ast.Constant, ast.Call, ast.Attribute, ast.Subscript, ast.Expr, ast.Pass,
    ast.operator, ast.unaryop, ast.cmpop, ast.boolop, ast.expr_context,
)
_MONITOR_CALLS = {"abs", "min", "max", "float"}


def _check_monitor_source(tree: ast.Module) -> None:
    """The monitor's grammar (compiled by numba, run by Python on the numpy path): one
    ``def monitor(xt, yt, p)`` of assignments, ``if``/``return`` and arithmetic on floats, ``p[i]``
    with an integer literal, ``math.<name>`` and the calls abs, min, max, float.  Anything else —
    imports, other modules, attribute access, loops, strings, nested functions — is a ValueError
    naming the construct, before numba or ``exec`` see the source."""
    if len(tree.body) != 1:
        raise ValueError("monitor source must hold only def monitor(xt, yt, p)")
    fn = tree.body[0]
    known = {a.arg for a in fn.args.args} | {"math"} | _MONITOR_CALLS | {
        t.id for node in ast.walk(tree) if isinstance(node, ast.Assign | ast.AugAssign)
        for t in (node.targets if isinstance(node, ast.Assign) else [node.target]) if isinstance(t, ast.Name)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id not in known:
            raise ValueError(f"monitor source: unknown name {node.id[:40]!r} (the arguments, assigned "
                             "locals, math, abs, min, max, float)")
        if not isinstance(node, _MONITOR_NODES):
            raise ValueError(f"monitor source: {type(node).__name__} is not allowed (arithmetic, if/return, "
                             "p[i], math.<function> only)")
        if isinstance(node, ast.FunctionDef) and (node is not tree.body[0] or node.decorator_list):
            raise ValueError("monitor source: only one undecorated def monitor(xt, yt, p)")
        if isinstance(node, ast.Attribute) and not (
                isinstance(node.value, ast.Name) and node.value.id == "math"
                and not node.attr.startswith("_")):
            raise ValueError("monitor source: attribute access other than math.<function> is not allowed")
        if isinstance(node, ast.Name) and node.id.startswith("__"):
            raise ValueError(f"monitor source: the name {node.id!r} is not allowed")
        if isinstance(node, ast.Call) and not (
                (isinstance(node.func, ast.Name) and node.func.id in _MONITOR_CALLS)
                or isinstance(node.func, ast.Attribute)) or isinstance(node, ast.Call) and node.keywords:
            raise ValueError("monitor source: only math.<function>, abs, min, max and float may be called")
        if isinstance(node, ast.Subscript) and not (
                isinstance(node.value, ast.Name) and node.value.id == "p"
                and isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, int)
                and not isinstance(node.slice.value, bool)):
            raise ValueError("monitor source: only p[i] with an integer literal i may be subscripted")
        if isinstance(node, ast.Constant) and not (isinstance(node.value, int | float) or node.value is None):
            raise ValueError("monitor source: only numeric constants are allowed")


def _python_monitor(src: str):
    ns: dict[str, Any] = {"math": math}
    exec(compile(src, "<monitor>", "exec"), ns)  # noqa: S102 - user-supplied numeric source
    return ns["monitor"]


# ---------------------------------------------------------------------------------------------
# dispatch
# ---------------------------------------------------------------------------------------------


def _integrate(
    spec: LoopSpec,
    opts: Options,
    Y0: np.ndarray,
    alpha: np.ndarray,
    monitor: tuple[str, np.ndarray] | None,
    engine: str,
) -> tuple[dict[str, np.ndarray], str]:
    if engine not in ("auto", "compiled", "numpy"):
        raise ValueError(f"engine must be 'auto', 'compiled' or 'numpy'; got {engine!r}")
    use_compiled = engine != "numpy" and spec.law.kernel_source is not None
    if engine == "compiled" and spec.law.kernel_source is None:
        raise ValueError(f"engine='compiled' needs a law with kernel_source; {spec.law.name!r} has none")
    if use_compiled:
        try:
            return integrate_compiled(spec, opts, Y0, alpha, monitor), "compiled"
        except Exception as exc:
            if type(exc).__module__.startswith("numba") and monitor is not None:
                first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:200]
                raise ValueError(f"the monitor cannot be compiled by numba: {first}") from None
            if not isinstance(exc, ImportError):
                raise
            # the generated module cannot import numba: say so, get slower
            if engine == "compiled":
                raise ValueError(f"the compiled engine is unavailable: {exc}") from exc
            warnings.warn(f"compiled simulator unavailable ({exc}); using the numpy path", stacklevel=3)
    elif engine == "auto":
        warnings.warn(
            f"law {spec.law.name!r} has no kernel_source: integrating through its numpy view (slower)",
            stacklevel=3,
        )
    mon = None if monitor is None else _python_monitor(monitor[0])
    mp = None if monitor is None else monitor[1]
    return integrate_numpy(spec, opts, Y0, alpha, mon, mp), "numpy"


def _batch_result(
    spec: LoopSpec,
    opts: Options,
    raw: dict[str, np.ndarray],
    alpha: np.ndarray,
    engine: str,
    has_monitor: bool,
) -> BatchResult:
    n = spec.n
    Y = raw["Y"]
    status = np.array([STATUS_NAMES[int(c)] for c in raw["status"]], dtype=object).astype(str)
    fS = sS = None
    if spec.mode == "coupled":
        fz, fzh, fth = Y[:, :n], Y[:, n : 2 * n], Y[:, -1]
        if spec.n_extra:
            fS = vec_to_sym(Y[:, 2 * n : 2 * n + spec.n_extra], n)
    else:
        fz, fzh, fth = Y[:, :n], Y[:, :n].copy(), Y[:, n]
    sz = szh = sth = None
    if raw.get("samples") is not None:
        S = raw["samples"]
        sz = S[:, :, :n]
        szh = S[:, :, n : 2 * n] if spec.mode == "coupled" else S[:, :, :n]
        sth = S[:, :, -1]
        if spec.n_extra:
            sS = vec_to_sym(S[:, :, 2 * n : 2 * n + spec.n_extra], n)
    return BatchResult(
        final_z=fz.copy(),
        final_zhat=fzh.copy(),
        final_theta=fth.copy(),
        t_end=raw["t"].copy(),
        status=status,
        time_to_target=raw["time_to_target"].copy(),
        max_eps=raw["max_eps"].copy(),
        max_monitor=raw["max_monitor"].copy() if has_monitor else None,
        n_accepted=raw["n_accepted"].astype(np.int64),
        n_rejected=raw["n_rejected"].astype(np.int64),
        n_stiff=raw["n_stiff"].astype(np.int64),
        n_sign_changes=raw["n_sign_changes"].astype(np.int64),
        alpha=alpha,
        t_final=opts.t_final,
        engine=engine,
        mode=spec.mode,
        t_eval=opts.t_eval,
        samples_z=sz,
        samples_zhat=szh,
        samples_theta=sth,
        options={
            "rtol": opts.rtol,
            "atol": opts.atol,
            "target_tol": opts.target_tol,
            "eps_tol": opts.eps_tol,
            "box": opts.box,
            "noise_sigma": opts.noise_sigma,
            "bias": opts.bias.tolist(),
            "stop_on_target": opts.stop_on_target,
            "method": opts.method,
        },
        final_S=fS,
        samples_S=sS,
    )


# ---------------------------------------------------------------------------------------------
# public functions
# ---------------------------------------------------------------------------------------------


def simulate_batch(
    problem: Problem,
    law: FeedbackLaw,
    alpha: float | Sequence[float] | np.ndarray | None,
    z0: Any,
    zhat0: Any,
    t_final: float,
    *,
    K: Any = None,
    observer: Observer | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float | None = None,
    t_eval: Any = None,
    target_tol: float = 0.05,
    eps_tol: float = 0.05,
    stop_on_target: bool = True,
    box: float = 1e4,
    max_steps: int = 1_000_000,
    h0: float | None = None,
    noise_sigma: float = 0.0,
    bias: Any = 0.0,
    noise_dt: float = 0.01,
    seed: int = 0,
    theta0: Any = 0.0,
    monitor: tuple[str, Sequence[float]] | None = None,
    engine: str = "auto",
    method: str = "auto",
) -> BatchResult:
    """Integrate N copies of the coupled loop (7) from (z(0), ẑ(0)) = (z0[k], zhat0[k]).

    Parameters
    ----------
    problem : Problem
        Any :class:`~designkit.systems.Problem` whose law reads ``problem.feedback_indices`` of ẑ.
    law : FeedbackLaw
        The feedback u = λ(ẑ_i, ẑ_j).
    alpha : float, (N,) array_like or None
        α > 0 of the observer's gain K(α) = K₀ + α K₁ (by default the paper's K = (αI + A')C',
        K' = (α, 2, 0) for the drone): one value or one per trajectory.  May be None when the
        gain does not depend on α (a fixed ``K``, or an ``observer`` with K₁ = 0).
    z0 : (N, n) array_like
        Plant states (on the invariant manifold, else ValueError).
    zhat0 : (N, n) array_like
        Observer states ẑ(0).
    t_final : float
        Horizon T > 0.
    K : (n, p) array_like or None
        A fixed observer gain (α then only recorded).
    observer : Observer or None
        The observer (6) as an object (a :class:`~designkit.observers.ConstantGainObserver`);
        None: the paper's family, or ``K``.  Not together with ``K``.
    rtol : float
        Relative tolerance on (z, ẑ).
    atol : float or None
        Absolute tolerance; None is the method's default (:data:`DEFAULT_ATOL`).  The defaults
        give ≤ 1e-6 final-state error at T = 100 with either method.
    t_eval : (m,) array_like or None
        Optional sample grid (dense output) → ``samples_z``, ``samples_zhat``, ``samples_theta``.
    target_tol : float
        Radius of the target neighbourhood around ``problem.feedback_target`` (module docstring).
    eps_tol : float
        Bound on ‖ε‖ = ‖ẑ − z‖ for the target event.
    stop_on_target : bool
        Stop each trajectory at its target event.
    box : float
        Bounding box of |z_k|, |ẑ_k| (status ``left_box`` beyond).
    max_steps : int
        Accepted-step budget per trajectory.
    h0 : float or None
        Starting step; None (default): per trajectory by Hairer's algorithm
        (:func:`designkit.simulation.numpy_path.initial_steps`), as scipy and dopri5.f do.
    noise_sigma : float
        Standard deviation σ ≥ 0 of the measurement noise: the measured output is
        s = C z + β + w(t), with w a zero-order-hold Gaussian noise, a new independent sample
        every ``noise_dt`` (steps stop at the sample instants).
    bias : float or (p,) array_like
        The constant output bias β.
    noise_dt : float
        Hold time of one noise sample.
    seed : int
        Seed of the noise: trajectory k of the batch sees the noise sequence of (seed, k) whatever
        the other rows are and whichever engine runs it (:mod:`designkit.simulation.noise`).
    theta0 : float or (N,) array_like
        Initial heading θ(0) (one or per trajectory); θ̇ = u.
    monitor : (source, params) or None
        ``source`` defines ``def monitor(xt, yt, p)`` (``math`` and float arithmetic only, like a
        law's ``kernel_source``); it is evaluated at (ẑ_i, ẑ_j) at t = 0 and after every
        accepted step, and ``max_monitor`` holds its maximum (e.g. to check that the estimate
        stays in a sublevel set of a Lyapunov function of (9)).
    engine : str
        ``"auto"`` (compiled when the law has a ``kernel_source``), ``"compiled"`` or ``"numpy"``.
    method : str
        The Runge–Kutta pair, ``"auto"``, ``"dop853"`` or ``"dopri5"``; "auto" by
        :func:`choose_method` (recorded in ``options["method"]``).

    Returns
    -------
    BatchResult

    Raises
    ------
    ValueError
        If an argument is out of range or of the wrong shape (the message names it), z0 is off
        the invariant manifold, or both ``K`` and ``observer`` are given.
    """
    spec = build_spec(problem, law, "coupled", K, observer=observer)
    n = spec.n
    Z0 = _states(z0, "z0", n)
    ZH0 = _states(zhat0, "zhat0", n)
    if ZH0.shape[0] != Z0.shape[0]:
        raise ValueError(
            f"z0 and zhat0 must have the same number of rows; got {Z0.shape[0]} and {ZH0.shape[0]}"
        )
    _check_manifold(problem, Z0)
    N = Z0.shape[0]
    a = _alpha_vec(alpha, N, spec)
    alpha_run = np.where(np.isnan(a), 0.0, a)
    opts = Options.build(
        p=spec.p,
        t_final=t_final,
        rtol=rtol,
        atol=atol,
        h0=h0,
        max_steps=max_steps,
        box=box,
        target_tol=target_tol,
        eps_tol=eps_tol,
        stop_on_target=stop_on_target,
        noise_sigma=noise_sigma,
        bias=bias,
        seed=seed,
        noise_dt=noise_dt,
        t_eval=t_eval,
        method=choose_method(spec, alpha_run, method, monitor is not None, t_eval is not None),
    )
    th0 = np.broadcast_to(np.array(theta0, dtype=float), (N,))
    if not np.all(np.isfinite(th0)):
        raise ValueError("theta0 must be finite")
    mon = _parse_monitor(monitor)
    parts = [Z0, ZH0]
    if spec.n_extra:  # the Kalman-like observer's S(0), the same for every row
        parts.append(np.broadcast_to(sym_to_vec(spec.observer.S0), (N, spec.n_extra)))
    Y0 = np.concatenate([*parts, th0[:, None]], axis=1)
    raw, eng = _integrate(spec, opts, Y0, alpha_run, mon, engine)
    return _batch_result(spec, opts, raw, a, eng, mon is not None)


def simulate_feedback_batch(
    problem: Problem,
    law: FeedbackLaw,
    xt_yt0: Any = None,
    t_final: float = 100.0,
    *,
    z0: Any = None,
    rtol: float = DEFAULT_RTOL,
    atol: float | None = None,
    t_eval: Any = None,
    target_tol: float = 0.05,
    stop_on_target: bool = True,
    box: float = 1e4,
    max_steps: int = 1_000_000,
    h0: float | None = None,
    theta0: Any = 0.0,
    monitor: tuple[str, Sequence[float]] | None = None,
    engine: str = "auto",
    method: str = "auto",
) -> BatchResult:
    """Integrate the state-feedback loop (9) (u evaluated at the true state) for N initial states.

    This is the coupled loop (7) with ẑ(0) = z(0): the error ε = ẑ − z solves
    ε̇ = (A + uB − KC) ε with ε(0) = 0, so ε ≡ 0 exactly for every α and K, and the loop is
    ż = A z + u(z_i, z_j) B z + b (for the drone (9) lifted to 𝒵).  Only z (and θ) are integrated;
    ``final_zhat`` equals ``final_z`` and ``max_eps`` is 0.

    Give the initial states either as moving-frame points ``xt_yt0`` (N, 2) (z0 built by
    :func:`z_from_reduced`) or directly as ``z0`` (N, n) on the manifold.  The target event only
    tests the distance to the feedback target (:data:`FEEDBACK_EPS_TOL`).

    Parameters
    ----------
    problem : Problem
        The problem; its law reads ``problem.feedback_indices`` of z.
    law : FeedbackLaw
        The feedback u = λ(z_i, z_j).
    xt_yt0 : (N, 2) array_like or None
        Initial moving-frame points (x̃, ỹ); exactly one of ``xt_yt0`` and ``z0``.
    t_final : float
        Horizon T > 0.
    z0 : (N, n) array_like or None
        Initial states on the invariant manifold.
    rtol : float
        Relative tolerance.
    atol : float or None
        Absolute tolerance; None: the method's :data:`DEFAULT_ATOL`.
    t_eval : (m,) array_like or None
        Optional sample grid.
    target_tol : float
        Radius of the target neighbourhood.
    stop_on_target : bool
        Stop each trajectory at its target event.
    box : float
        Bounding box of |z_k|.
    max_steps : int
        Accepted-step budget per trajectory.
    h0 : float or None
        Starting step; None: Hairer's per trajectory.
    theta0 : float or (N,) array_like
        Initial heading θ(0).
    monitor : (source, params) or None
        As in :func:`simulate_batch`, evaluated at (z_i, z_j).
    engine : str
        ``"auto"``, ``"compiled"`` or ``"numpy"``.
    method : str
        ``"auto"``, ``"dop853"`` or ``"dopri5"``.

    Returns
    -------
    BatchResult
        With ``final_zhat`` = ``final_z``, ``max_eps`` = 0 and ``alpha`` NaN.

    Raises
    ------
    ValueError
        If not exactly one of ``xt_yt0`` and ``z0`` is given, or an argument is out of range.
    """
    spec = build_spec(problem, law, "feedback", None)
    if (xt_yt0 is None) == (z0 is None):
        raise ValueError("give exactly one of xt_yt0 (N, 2) and z0 (N, n)")
    Z0 = z_from_reduced(problem, xt_yt0) if z0 is None else _states(z0, "z0", spec.n)
    _check_manifold(problem, Z0)
    N = Z0.shape[0]
    opts = Options.build(  # no noise, no bias: the measurement does not enter (9)
        p=spec.p,
        t_final=t_final,
        rtol=rtol,
        atol=atol,
        h0=h0,
        max_steps=max_steps,
        box=box,
        target_tol=target_tol,
        eps_tol=FEEDBACK_EPS_TOL,
        stop_on_target=stop_on_target,
        t_eval=t_eval,
        method=choose_method(spec, np.zeros(0), method, monitor is not None, t_eval is not None),
    )
    th0 = np.broadcast_to(np.array(theta0, dtype=float), (N,))
    if not np.all(np.isfinite(th0)):
        raise ValueError("theta0 must be finite")
    mon = _parse_monitor(monitor)
    Y0 = np.concatenate([Z0, th0[:, None]], axis=1)
    raw, eng = _integrate(spec, opts, Y0, np.zeros(N), mon, engine)
    return _batch_result(spec, opts, raw, np.full(N, np.nan), eng, mon is not None)


def simulate_loop(loop: ClosedLoop, z0: Any, zhat0: Any, t_final: float, **kwargs: Any) -> BatchResult:
    """Integrate N copies of a :class:`~designkit.observers.ClosedLoop` (7) from (z0[k], zhat0[k]).

    The loop carries the problem, the law, the observer (6) and α (validated once, in the loop);
    this is :func:`simulate_batch` with those, and the observer's K₀, K₁ are what the integrators
    read (the gain is data, not code: one compiled kernel serves every constant-gain observer of
    the same system and law).  For an observer whose gain does not depend on α (K₁ = 0) α is not
    passed on, and the result's ``alpha`` is NaN as for a fixed ``K``.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop (problem, law, observer, α).
    z0 : (N, n) array_like
        Plant states on the invariant manifold.
    zhat0 : (N, n) array_like
        Observer states ẑ(0).
    t_final : float
        Horizon T > 0.
    **kwargs
        Keyword arguments of :func:`simulate_batch` other than ``K`` and ``observer`` (the loop
        has its observer).

    Returns
    -------
    BatchResult

    Raises
    ------
    ValueError
        If ``loop`` is not a ClosedLoop, ``K`` or ``observer`` is passed, or as
        :func:`simulate_batch`.
    """
    if not isinstance(loop, ClosedLoop):
        raise ValueError(f"loop must be a designkit ClosedLoop; got {type(loop).__name__}")
    for name in ("K", "observer"):
        if name in kwargs:
            raise ValueError(f"{name} cannot be given with a ClosedLoop: the loop carries its observer")
    spec = loop_spec(loop)  # rejects an observer the simulator cannot integrate, before any work
    alpha = loop.alpha if spec.observer.depends_on_alpha else None
    return simulate_batch(loop.problem, loop.law, alpha, z0, zhat0, t_final, observer=loop.observer, **kwargs)


def simulate(
    problem: Problem,
    law: FeedbackLaw,
    alpha: float | None,
    x0: Sequence[float] | None = None,
    *,
    z0: Sequence[float] | None = None,
    zhat0: Sequence[float],
    t_final: float,
    t_eval: Any = None,
    n_points: int = 2001,
    K: Any = None,
    stop_on_target: bool = False,
    **kwargs: Any,
) -> Trajectory:
    """One trajectory of the coupled loop (7), sampled on a grid, in both frames for the drone.

    Give the initial plant state as ``x0 = (x, y, θ)`` in the original frame of (1) (mapped by the
    rotation (3), (x̃, ỹ)' = R(θ)(x, y)', and the embedding z = (x̃² + ỹ², x̃, ỹ)), or as ``z0`` on
    the manifold (then θ(0) = 0).  ``zhat0`` is the observer's initial state ẑ(0).  The samples are
    the dense output on ``t_eval`` (default ``n_points`` equally spaced times in [0, t_final]);
    by default the trajectory runs to ``t_final`` (``stop_on_target=False``) and reports the
    first entry into the target neighbourhood as ``time_to_target``.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback u = λ(ẑ_i, ẑ_j).
    alpha : float or None
        α > 0 of the observer's gain K(α) (None for a gain that does not depend on α).
    x0 : (3,) sequence of float or None
        Initial (x, y, θ) of the original model (1); exactly one of ``x0`` and ``z0``.
    z0 : (n,) sequence of float or None
        Initial plant state on the invariant manifold.
    zhat0 : (n,) sequence of float
        Initial observer state ẑ(0).
    t_final : float
        Horizon T > 0.
    t_eval : (m,) array_like or None
        Sample times; None: ``n_points`` equally spaced in [0, T].
    n_points : int
        Number of samples (≥ 2) when ``t_eval`` is None.
    K : (n, p) array_like or None
        A fixed observer gain.
    stop_on_target : bool
        Stop at the target event (default: run on to ``t_final``).
    **kwargs
        Further keyword arguments of :func:`simulate_batch` (``observer``, ``rtol``, ``atol``,
        ``noise_sigma``, ``engine``, ``method``, …).

    Returns
    -------
    Trajectory

    Raises
    ------
    ValueError
        If not exactly one of ``x0`` and ``z0`` is given, ``x0`` is given for a problem without a
        planar original model, or an argument is out of range.
    """
    if (x0 is None) == (z0 is None):
        raise ValueError("give exactly one of x0 = (x, y, θ) and z0")
    frame = planar_frame(problem)
    theta0 = 0.0
    if x0 is not None:
        if frame is None:
            raise ValueError(
                f"x0 needs a problem with a planar original model (x, y, θ); use z0 for {problem.name!r}"
            )
        x0a = _states(x0, "x0", 3)[0]
        if z0 is None:
            c, s = math.cos(x0a[2]), math.sin(x0a[2])
            w = np.array([[c * x0a[0] + s * x0a[1], -s * x0a[0] + c * x0a[1]]])
            z0a = z_from_reduced(problem, w)
        theta0 = float(x0a[2])
    else:
        z0a = _states(z0, "z0", problem.system.n)
        if z0a.shape[0] != 1:
            raise ValueError("simulate takes one initial state; use simulate_batch for several")
    zh = _states(zhat0, "zhat0", problem.system.n)
    if zh.shape[0] != 1:
        raise ValueError("simulate takes one observer state zhat0")
    tf = _pos(t_final, "t_final")
    if t_eval is None:
        if int(n_points) < 2:
            raise ValueError(f"n_points must be ≥ 2; got {n_points!r}")
        t_eval = np.linspace(0.0, tf, int(n_points))
    res = simulate_batch(
        problem,
        law,
        alpha,
        z0a,
        zh,
        tf,
        K=K,
        t_eval=t_eval,
        theta0=theta0,
        stop_on_target=stop_on_target,
        **kwargs,
    )
    te = res.t_eval
    keep = te <= res.t_end[0] * (1 + 1e-12)
    t = te[keep]
    z = res.samples_z[0][keep]
    zhat = res.samples_zhat[0][keep]
    theta = res.samples_theta[0][keep]
    S_samples = None if res.samples_S is None else res.samples_S[0][keep]
    i0, i1 = problem.feedback_indices
    u = np.asarray(law(zhat[:, i0], zhat[:, i1]), float)
    s = problem.system.output(z)
    x = y = xh = yh = None
    if frame is not None:
        j0, j1 = frame
        c, sn = np.cos(theta), np.sin(theta)
        # inverse of the rotation (3): (x, y)' = R(θ)' (x̃, ỹ)'
        x = c * z[:, j0] - sn * z[:, j1]
        y = sn * z[:, j0] + c * z[:, j1]
        xh = c * zhat[:, j0] - sn * zhat[:, j1]
        yh = sn * zhat[:, j0] + c * zhat[:, j1]
    ttt = float(res.time_to_target[0])
    return Trajectory(
        t=t,
        z=z,
        zhat=zhat,
        u=u,
        theta=theta,
        s=s,
        status=str(res.status[0]),
        t_end=float(res.t_end[0]),
        time_to_target=None if not math.isfinite(ttt) else ttt,
        max_eps=float(res.max_eps[0]),
        n_sign_changes=int(res.n_sign_changes[0]),
        n_accepted=int(res.n_accepted[0]),
        n_rejected=int(res.n_rejected[0]),
        n_stiff=int(res.n_stiff[0]),
        alpha=float(res.alpha[0]),
        x=x,
        y=y,
        xhat=xh,
        yhat=yh,
        engine=res.engine,
        method=str(res.options["method"]),
        S=S_samples,
    )
