"""Finite-window observability Gramians of the time-varying pair (C, A + u(t)B).

For an input signal u(t), the linear part of (5) along the trajectory is ż = M(t) z with
M(t) = A + u(t)B and transition matrix Φ(s, t₀).  The observability Gramian of the window
[t₀, t₀ + T] is

    W(t₀, t₀ + T) = ∫_{t₀}^{t₀+T} Φ(s, t₀)' C'C Φ(s, t₀) ds,                              (G)

positive definite iff the pair is observable on the window; λ_min(W) measures how well the
window's output determines the initial error.  Sliding the window along a closed-loop input
shows the dips of λ_min where u(t) passes through a singular input (u = 0 for the drone).

Computation (one route; the tests use another): the block matrix X = [[Φ^{−T}, Φ^{−T}W], [0, Φ]]
solves the *linear* system Ẋ = L(t) X with L = [[−M', C'C], [0, M]] (Van Loan's construction),
so W = Φ' X₁₂.  X is advanced with the fourth-order Magnus integrator with two Gauss points per
step,

    X(t + h) = exp(h/2 (L₁ + L₂) + (√3/12) h² [L₂, L₁]) X(t),   Lᵢ = L(t + cᵢ h),          (M4)

c₁,₂ = 1/2 ∓ √3/6.  For a piecewise-constant input (M4) is exact (the Van Loan formula).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from designkit.systems import StateAffineSystem, as_matrix

__all__ = ["InputSignal", "SlidingGramian", "input_signal", "observability_gramian", "sliding_gramian"]

_C1 = 0.5 - np.sqrt(3.0) / 6.0
_C2 = 0.5 + np.sqrt(3.0) / 6.0


@dataclass(frozen=True)
class InputSignal:
    """A scalar input u(t) on [t_start, t_end], as a vectorized callable.

    Parameters
    ----------
    fn : callable
        t (ndarray) ↦ u(t) (ndarray of the same shape).
    t_start, t_end : float
        The interval on which the signal is defined (±inf for a constant).
    description : str, optional
        What the signal is, for reports.
    """

    fn: Callable[[np.ndarray], np.ndarray]
    t_start: float
    t_end: float
    description: str = ""

    def __call__(self, t: Any) -> np.ndarray:
        """u(t) as a float array of the shape of ``t``."""
        return np.asarray(self.fn(np.asarray(t, dtype=float)), dtype=float)


def input_signal(
    u: float | Callable[[Any], Any] | tuple[Any, Any] | InputSignal,
    t_start: float = 0.0,
    t_end: float = np.inf,
) -> InputSignal:
    """Make an :class:`InputSignal` from a constant, a callable u(t), or samples (t, u).

    Parameters
    ----------
    u : float, callable, tuple (t, u) of arrays, or InputSignal
        A constant input, a function u(t) (vectorized or scalar), or samples interpolated
        linearly that define the signal only on [t[0], t[-1]]; an InputSignal is returned as is.
    t_start, t_end : float, optional
        The interval of a callable input.

    Returns
    -------
    InputSignal
        The vectorized signal.

    Raises
    ------
    ValueError
        If the samples are not two equal-length strictly increasing arrays of ≥ 2 entries, or a
        constant is not a finite number.
    """
    if isinstance(u, InputSignal):
        return u
    if isinstance(u, tuple) and len(u) == 2:
        ts = as_matrix(u[0], "u samples t", 1)
        us = as_matrix(u[1], "u samples u", 1)
        if ts.shape != us.shape or ts.size < 2:
            raise ValueError(f"u samples (t, u) must be two equal-length arrays of ≥ 2 entries; "
                             f"got shapes {ts.shape} and {us.shape}")
        if np.any(np.diff(ts) <= 0):
            raise ValueError("u samples t must be strictly increasing")
        return InputSignal(lambda t: np.interp(t, ts, us), float(ts[0]), float(ts[-1]),
                           "sampled input (linear interpolation)")
    if callable(u):
        f = u

        def _fn(t: np.ndarray) -> np.ndarray:
            try:
                v = np.asarray(f(t), dtype=float)
                if v.shape == t.shape:
                    return v
            except (TypeError, ValueError):
                pass
            return np.array([float(f(float(s))) for s in t.ravel()]).reshape(t.shape)

        return InputSignal(_fn, float(t_start), float(t_end), "callable u(t)")
    try:
        c = float(u)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"u must be a number, a callable u(t) or samples (t, u); got {u!r}") from exc
    if not np.isfinite(c):
        raise ValueError(f"u must be finite; got {u!r}")
    return InputSignal(lambda t: np.full(np.shape(t), c), -np.inf, np.inf, f"u ≡ {c:g}")


def expm_batch(X: np.ndarray, degree: int = 12, radius: float = 0.25) -> np.ndarray:
    """exp of a stack of small matrices (..., m, m) by scaling and squaring with Taylor(degree).

    X is scaled by 2^−s so that its ∞-norm is ≤ ``radius``; the truncation error of the Taylor
    polynomial is then ≤ radius^(d+1)/(d+1)! (≈ 2.4e−18 for the defaults) relative, before the s
    squarings.  scipy.linalg.expm gives the same to round-off but is ~100× slower on stacks of
    6 × 6 matrices.

    Parameters
    ----------
    X : (..., m, m) array_like
        The matrices.
    degree : int, optional
        Degree d of the Taylor polynomial.
    radius : float, optional
        The ∞-norm bound after scaling.

    Returns
    -------
    ndarray
        exp(X), shape (..., m, m).
    """
    X = np.asarray(X, dtype=float)
    norms = np.max(np.sum(np.abs(X), axis=-1), axis=-1)
    s = int(max(0, np.ceil(np.log2(max(float(np.max(norms, initial=0.0)), 1e-300) / radius))))
    Y = X / 2.0**s
    eye = np.broadcast_to(np.eye(X.shape[-1]), X.shape)
    E = eye + Y / degree
    for k in range(degree - 1, 0, -1):
        E = eye + (Y @ E) / k
    for _ in range(s):
        E = E @ E
    return E


def _block_generators(system: StateAffineSystem, uvals: np.ndarray) -> np.ndarray:
    """L(u) = [[−(A + uB)', C'C], [0, A + uB]] for each u in ``uvals`` → (len, 2n, 2n)."""
    n = system.n
    M = system.A[None] + uvals[:, None, None] * system.B[None]
    L = np.zeros((uvals.size, 2 * n, 2 * n))
    L[:, :n, :n] = -np.transpose(M, (0, 2, 1))
    L[:, :n, n:] = system.C.T @ system.C
    L[:, n:, n:] = M
    return L


def _step_propagators(system: StateAffineSystem, sig: InputSignal, grid: np.ndarray,
                      check_bounds: bool) -> np.ndarray:
    """exp(Ω_k) of (M4) for each step [grid[k], grid[k+1]] → (K, 2n, 2n)."""
    h = np.diff(grid)
    t1 = grid[:-1] + _C1 * h
    t2 = grid[:-1] + _C2 * h
    u1, u2 = sig(t1), sig(t2)
    uu = np.concatenate([u1, u2])
    if not np.all(np.isfinite(uu)):
        raise ValueError("u(t) returned non-finite values on the window")
    if check_bounds:
        tol = 1e-9 * max(1.0, abs(system.u_min), abs(system.u_max))
        lo, hi = float(np.min(uu)), float(np.max(uu))
        if lo < system.u_min - tol or hi > system.u_max + tol:
            raise ValueError(f"u(t) leaves the input bounds [{system.u_min:g}, {system.u_max:g}]: "
                             f"range [{lo:g}, {hi:g}] (pass check_bounds=False to allow)")
    L1 = _block_generators(system, u1)
    L2 = _block_generators(system, u2)
    omega = 0.5 * h[:, None, None] * (L1 + L2) + (np.sqrt(3.0) / 12.0) * (h**2)[:, None, None] * (
        L2 @ L1 - L1 @ L2
    )
    return expm_batch(omega)


def _gramians_from_products(P: np.ndarray, n: int) -> np.ndarray:
    Phi = P[..., n:, n:]
    W = np.swapaxes(Phi, -1, -2) @ P[..., :n, n:]
    return 0.5 * (W + np.swapaxes(W, -1, -2))


def _check_time(value: float, name: str, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number; got {value!r}") from exc
    if not np.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"{name} must be {'a positive' if positive else 'a'} finite number; got {value!r}")
    return v


def observability_gramian(
    system: StateAffineSystem,
    u: float | Callable[[Any], Any] | tuple[Any, Any] | InputSignal,
    t0: float,
    T: float,
    *,
    steps: int | None = None,
    check_bounds: bool = True,
) -> np.ndarray:
    """W(t₀, t₀ + T) of (G) for the pair (C, A + u(t)B), by the Magnus scheme (M4).

    W(t₀, t₀ + T) = ∫ Φ(t, t₀)' C'C Φ(t, t₀) dt along ż = (A + u(t)B) z.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    u : float, callable, tuple (t, u) or InputSignal
        The input on the window (see :func:`input_signal`).
    t0 : float
        The window start t₀.
    T : float
        The window length T > 0.
    steps : int, optional
        Number of equal steps on the window (default max(50, ⌈100 T⌉)); error O(h⁴) for smooth u.
    check_bounds : bool, optional
        Require u(t) ∈ [u_min, u_max] at the quadrature nodes.

    Returns
    -------
    ndarray
        The symmetric (n, n) Gramian.

    Raises
    ------
    ValueError
        If ``system`` is not a StateAffineSystem, a time is not finite (T not positive),
        ``steps`` < 1, or the input leaves its bounds.
    """
    if not isinstance(system, StateAffineSystem):
        raise ValueError(f"system must be a StateAffineSystem; got {type(system).__name__}")
    t0 = _check_time(t0, "t0")
    T = _check_time(T, "T", positive=True)
    sig = input_signal(u, t0, t0 + T)
    k = max(50, int(np.ceil(100 * T))) if steps is None else int(steps)
    if k < 1:
        raise ValueError(f"steps must be a positive integer; got {steps!r}")
    grid = np.linspace(t0, t0 + T, k + 1)
    E = _step_propagators(system, sig, grid, check_bounds)
    P = np.eye(2 * system.n)
    for Ek in E:
        P = Ek @ P
    return _gramians_from_products(P, system.n)


@dataclass(frozen=True)
class SlidingGramian:
    """Gramians W(t₀, t₀ + T) of (G) on sliding windows.

    Parameters
    ----------
    t_start : (m,) ndarray
        The window starts t₀.
    window : float
        The window length T.
    gramians : (m, n, n) ndarray
        W(t₀, t₀ + T) for each window.
    lambda_min, lambda_max : (m,) ndarray
        The extreme eigenvalues of each W.
    u_abs_min : (m,) ndarray
        min |u| over the quadrature nodes of each window.
    step : float
        The integration step h.
    """

    t_start: np.ndarray
    window: float
    gramians: np.ndarray
    lambda_min: np.ndarray
    lambda_max: np.ndarray
    u_abs_min: np.ndarray
    step: float

    @property
    def t_center(self) -> np.ndarray:
        """Window centres t₀ + T/2 (where a plot against u(t) puts λ_min)."""
        return self.t_start + 0.5 * self.window

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: window, step, number of windows and the extremes of λ_min."""
        i = int(np.argmin(self.lambda_min))
        return {
            "window": self.window,
            "step": self.step,
            "n_windows": int(self.t_start.size),
            "lambda_min_min": float(self.lambda_min[i]),
            "lambda_min_argmin_t_center": float(self.t_center[i]),
            "lambda_min_max": float(np.max(self.lambda_min)),
        }


def sliding_gramian(
    system: StateAffineSystem,
    u: float | Callable[[Any], Any] | tuple[Any, Any] | InputSignal,
    t_start: float,
    t_end: float,
    window: float,
    *,
    step: float = 0.01,
    stride: int = 1,
    check_bounds: bool = True,
) -> SlidingGramian:
    """W(t₀, t₀ + T) of (G) and its eigenvalues for t₀ = t_start, t_start + stride·h, …

    The windows lie in [t_start, t_end]; T = ``window`` is rounded to a whole number of steps
    h ≈ ``step``.  All windows share the per-step propagators of (M4) and are advanced together.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    u : float, callable, tuple (t, u) or InputSignal
        The input (see :func:`input_signal`); samples must cover [t_start, t_end].
    t_start, t_end : float
        The interval covered by the windows.
    window : float
        The window length T > 0, at most t_end − t_start.
    step : float, optional
        The integration step h > 0 (adjusted so that T/h is whole).
    stride : int, optional
        Windows start every ``stride`` steps.
    check_bounds : bool, optional
        Require u(t) ∈ [u_min, u_max] at the quadrature nodes.

    Returns
    -------
    SlidingGramian
        The Gramians and their extreme eigenvalues, window by window.

    Raises
    ------
    ValueError
        If ``system`` is not a StateAffineSystem, the window is longer than the interval, a
        time or step is invalid, ``stride`` is not a positive integer, or the samples do not
        cover the interval.
    """
    if not isinstance(system, StateAffineSystem):
        raise ValueError(f"system must be a StateAffineSystem; got {type(system).__name__}")
    t_start = _check_time(t_start, "t_start")
    t_end = _check_time(t_end, "t_end")
    T = _check_time(window, "window", positive=True)
    h = _check_time(step, "step", positive=True)
    if t_end - t_start < T:
        raise ValueError(f"window={T:g} is longer than [t_start, t_end] = [{t_start:g}, {t_end:g}]")
    if int(stride) != stride or int(stride) < 1:
        raise ValueError(f"stride must be a positive integer; got {stride!r}")
    sig = input_signal(u, t_start, t_end)
    if t_start < sig.t_start - 1e-12 or t_end > sig.t_end + 1e-12:
        raise ValueError(f"[t_start, t_end] = [{t_start:g}, {t_end:g}] exceeds the input samples' "
                         f"range [{sig.t_start:g}, {sig.t_end:g}]")
    m = max(1, int(round(T / h)))
    h = T / m
    K = int(np.floor((t_end - t_start) / h + 1e-9))
    grid = t_start + h * np.arange(K + 1)
    E = _step_propagators(system, sig, grid, check_bounds)
    starts = np.arange(0, K - m + 1, int(stride))
    n2 = 2 * system.n
    P = np.broadcast_to(np.eye(n2), (starts.size, n2, n2)).copy()
    for j in range(m):
        P = E[starts + j] @ P
    W = _gramians_from_products(P, system.n)
    eig = np.linalg.eigvalsh(W)
    nodes = np.concatenate([grid[:-1] + _C1 * h, grid[:-1] + _C2 * h]).reshape(2, -1)
    uabs = np.abs(sig(nodes)).min(axis=0)
    u_abs_min = np.array([uabs[s:s + m].min() for s in starts])
    return SlidingGramian(
        t_start=grid[starts], window=T, gramians=W, lambda_min=eig[:, 0], lambda_max=eig[:, -1],
        u_abs_min=u_abs_min, step=h,
    )
