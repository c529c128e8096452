"""Basin helper: sample initial states, run a batch, summarize convergence and time to target.

The fraction of a sampled set of initial conditions (z(0), ẑ(0)) ∈ 𝒵 × ℝⁿ whose trajectory of (7)
enters the target neighbourhood before the horizon estimates how much of that set lies in the
basin of attraction of (z*, z*) (Theorem 2: any bounded set is covered for α > α₀).  The
fraction comes with a Wilson 95 % interval (binomial sampling error only: a trajectory that has
not converged by ``t_final`` counts as not converged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.simulation.engine import BatchResult, simulate_batch, z_from_reduced
from designkit.systems import Problem

__all__ = ["BasinStats", "basin_statistics", "sample_initial_states", "estimate_basin", "wilson_interval"]


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion k/n (95 % by default).

    Parameters
    ----------
    k : int
        Successes.
    n : int
        Trials (n ≤ 0 gives the vacuous interval [0, 1]).
    z : float
        The normal quantile (1.96 for 95 %).

    Returns
    -------
    (float, float)
        The interval (lo, hi) ⊂ [0, 1].
    """
    if n <= 0:
        return (0.0, 1.0)
    p = k / n
    den = 1.0 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, c - h), min(1.0, c + h))


@dataclass(frozen=True)
class BasinStats:
    """Convergence statistics of a batch.

    ``fraction`` = converged / n with its Wilson 95 % interval ``ci95``; ``time_to_target`` holds
    min / median / mean / p90 / max of the time to target over the converged trajectories (None
    when none converged); ``counts`` the number per status.
    """

    n: int
    n_converged: int
    fraction: float
    ci95: tuple[float, float]
    counts: dict[str, int]
    time_to_target: dict[str, float] | None
    t_final: float
    alpha: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "n": self.n,
            "n_converged": self.n_converged,
            "fraction": self.fraction,
            "ci95": list(self.ci95),
            "counts": dict(self.counts),
            "time_to_target": self.time_to_target,
            "t_final": self.t_final,
            "alpha": self.alpha,
        }


def basin_statistics(result: BatchResult) -> BasinStats:
    """Summarize a :class:`BatchResult`: converged fraction (Wilson 95 %) and time-to-target stats.

    Parameters
    ----------
    result : BatchResult
        A batch of the loop (7).

    Returns
    -------
    BasinStats

    Raises
    ------
    ValueError
        If ``result`` is not a BatchResult.
    """
    if not isinstance(result, BatchResult):
        raise ValueError(f"result must be a BatchResult; got {type(result).__name__}")
    conv = result.converged
    k, n = int(conv.sum()), result.n
    ttt = result.time_to_target[conv & np.isfinite(result.time_to_target)]
    tstats = None
    if ttt.size:
        tstats = {
            "min": float(ttt.min()),
            "median": float(np.median(ttt)),
            "mean": float(ttt.mean()),
            "p90": float(np.quantile(ttt, 0.9)),
            "max": float(ttt.max()),
        }
    a = result.alpha[np.isfinite(result.alpha)]
    astats = {"min": float(a.min()), "max": float(a.max())} if a.size else {}
    return BasinStats(
        n=n,
        n_converged=k,
        fraction=k / n,
        ci95=wilson_interval(k, n),
        counts=result.counts(),
        time_to_target=tstats,
        t_final=result.t_final,
        alpha=astats,
    )


def sample_initial_states(
    problem: Problem,
    n: int,
    *,
    half_width: float = 10.0,
    sigma: float = 3.0,
    seed: int = 0,
    center: Any = None,
) -> tuple[np.ndarray, np.ndarray]:
    """n initial pairs: (x̃, ỹ) uniform in center + [−half_width, half_width]², z(0) = φ(x̃, ỹ) on the
    manifold, ẑ(0) = z(0) + N(0, σ² I) (seeded).  The issue's test set is the default (center 0,
    half-width 10, σ = 3).

    Parameters
    ----------
    problem : Problem
        The problem (its embedding φ builds z(0)).
    n : int
        Number of pairs.
    half_width : float
        Half-width of the square of (x̃, ỹ).
    sigma : float
        Standard deviation σ ≥ 0 of ẑ(0) − z(0).
    seed : int
        Seed of numpy's default generator.
    center : (2,) array_like or None
        Centre of the square (default 0).

    Returns
    -------
    z0, zhat0 : (n, n_z) ndarray
        Plant and observer states.

    Raises
    ------
    ValueError
        If ``n``, ``half_width`` or ``sigma`` is out of range.
    """
    try:
        nn = int(n)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"n must be a positive integer; got {n!r}") from exc
    if nn <= 0:
        raise ValueError(f"n must be a positive integer; got {n!r}")
    hw = float(half_width)
    sg = float(sigma)
    if not (math.isfinite(hw) and hw > 0):
        raise ValueError(f"half_width must be positive; got {half_width!r}")
    if not (math.isfinite(sg) and sg >= 0):
        raise ValueError(f"sigma must be non-negative; got {sigma!r}")
    c = np.zeros(2) if center is None else np.asarray(center, float).reshape(2)
    rng = np.random.default_rng(seed)
    w = c + rng.uniform(-hw, hw, (nn, 2))
    z0 = z_from_reduced(problem, w)
    zh0 = z0 + rng.normal(0.0, sg, z0.shape)
    return z0, zh0


def estimate_basin(
    problem: Problem,
    law: FeedbackLaw,
    alpha: Any,
    *,
    n: int = 1000,
    t_final: float = 100.0,
    z0: Any = None,
    zhat0: Any = None,
    half_width: float = 10.0,
    sigma: float = 3.0,
    seed: int = 0,
    **kwargs: Any,
) -> tuple[BasinStats, BatchResult]:
    """Run (7) from ``z0``/``zhat0`` (or from :func:`sample_initial_states`) and summarize.

    Keyword arguments go to :func:`simulate_batch` (``target_tol``, ``eps_tol``, ``monitor`` …).

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback.
    alpha : float or array_like
        α of the observer's gain (one or per trajectory).
    n : int
        Number of sampled states (when ``z0`` is None).
    t_final : float
        Horizon T.
    z0 : (N, n_z) array_like or None
        Plant states; with ``zhat0``, or neither.
    zhat0 : (N, n_z) array_like or None
        Observer states.
    half_width : float
        As in :func:`sample_initial_states`.
    sigma : float
        As in :func:`sample_initial_states`.
    seed : int
        As in :func:`sample_initial_states`.
    **kwargs
        Keyword arguments of :func:`simulate_batch` (``observer``, ``target_tol``, ``monitor``, …).

    Returns
    -------
    stats : BasinStats
    result : BatchResult

    Raises
    ------
    ValueError
        If only one of ``z0`` and ``zhat0`` is given, or as :func:`simulate_batch`.
    """
    if (z0 is None) != (zhat0 is None):
        raise ValueError("give both z0 and zhat0, or neither (then they are sampled)")
    if z0 is None:
        z0, zhat0 = sample_initial_states(problem, n, half_width=half_width, sigma=sigma, seed=seed)
    res = simulate_batch(problem, law, alpha, z0, zhat0, t_final, **kwargs)
    return basin_statistics(res), res
