"""Frozen-input observability of the state-affine system (5).

For a constant input u the linear part of (5) is the pair (C, A + uB).  Its observability matrix
(python-control's ``control.obsv``)

    O(u) = [C; C(A + uB); …; C(A + uB)^{n−1}]   ∈ ℝ^{pn × n}

has full column rank n exactly when the pair is observable (Kalman).  The smallest singular value
σ_min(O(u)) measures how far the pair is from losing rank; it is 0 on the singular input set
(:mod:`designkit.observability.singular`).  For the drone, O(u) = [[1, 0, 0], [0, 2, 0],
[0, 0, 2u]], so σ_min = min(1, 2, 2|u|) and the rank drops from 3 to 2 at u = 0 only.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from designkit.systems import StateAffineSystem, as_matrix

__all__ = [
    "PairObservability",
    "RankScan",
    "check_pair",
    "pair_observability",
    "frozen_rank",
    "frozen_observability",
    "rank_scan",
]


@dataclass(frozen=True)
class PairObservability:
    """Observability of one constant pair (C, M).

    Attributes
    ----------
    rank : int
        Numerical rank of O = obsv(M, C): the number of singular values above ``tol``.
    n : int
        State dimension; the pair is observable iff ``rank == n``.
    singular_values : (n,) array
        Singular values of O, descending.
    tol : float
        Rank threshold used, max(pn, n) · σ_max · machine-ε unless given (numpy's convention).
    u : float or None
        The frozen input, when the pair is (C, A + uB).
    """

    rank: int
    n: int
    singular_values: np.ndarray
    tol: float
    u: float | None = None

    @property
    def observable(self) -> bool:
        """True iff the observability matrix has full column rank n."""
        return self.rank == self.n

    @property
    def sigma_min(self) -> float:
        """Smallest singular value of the observability matrix (0 when rank-deficient)."""
        return float(self.singular_values[-1])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (keys u, rank, n, observable, sigma_min, singular_values, tol)."""
        return {
            "u": self.u,
            "rank": self.rank,
            "n": self.n,
            "observable": self.observable,
            "sigma_min": self.sigma_min,
            "singular_values": self.singular_values.tolist(),
            "tol": self.tol,
        }


def check_pair(M: Any, C: Any, m_name: str = "A", c_name: str = "C") -> tuple[np.ndarray, np.ndarray]:
    """Validate a pair (C, M): M square and finite, C finite with n columns.

    Parameters
    ----------
    M : (n, n) array_like
        The state matrix (A + uB, or A + uB − KC for the error pair).
    C : (p, n) array_like
        The output matrix.
    m_name : str, optional
        The name of ``M`` in error messages.
    c_name : str, optional
        The name of ``C`` in error messages.

    Returns
    -------
    M, C : ndarray
        Read-only float arrays.

    Raises
    ------
    ValueError
        If M is not square, C does not have n columns, or an entry is not finite.
    """
    M = as_matrix(M, m_name, 2)
    n = M.shape[0]
    if M.shape != (n, n):
        raise ValueError(f"{m_name} must be square; got shape {M.shape}")
    C = as_matrix(C, c_name, 2)
    if C.shape[1] != n:
        raise ValueError(
            f"{c_name} must have {n} columns to match {m_name} {M.shape}; got shape {C.shape}"
        )
    return M, C


def pair_observability(
    A: Any, C: Any, *, tol: float | None = None, u: float | None = None
) -> PairObservability:
    """Rank and singular values of the observability matrix obsv(A, C) of the pair (C, A).

    Parameters
    ----------
    A : (n, n) array_like
        The state matrix of the pair.
    C : (p, n) array_like
        The output matrix.
    tol : float, optional
        Singular values ≤ tol count as zero; default max(pn, n) · σ_max · ε (as numpy.linalg.
        matrix_rank).
    u : float, optional
        Recorded in the result (the frozen input the pair belongs to).

    Returns
    -------
    PairObservability
        Rank, singular values and the threshold used.

    Raises
    ------
    ValueError
        If the pair is malformed (see :func:`check_pair`) or ``tol`` is negative or not finite.
    """
    A, C = check_pair(A, C)
    n = A.shape[0]
    O = np.asarray(control.obsv(A, C), dtype=float)
    sv = np.linalg.svd(O, compute_uv=False)
    sv = np.concatenate([sv, np.zeros(n - sv.size)]) if sv.size < n else sv[:n]
    if tol is None:
        tol_f = float(max(O.shape) * (float(sv[0]) if sv.size else 0.0) * np.finfo(float).eps)
    else:
        tol_f = float(tol)
        if not np.isfinite(tol_f) or tol_f < 0:
            raise ValueError(f"tol must be a non-negative finite number; got tol={tol!r}")
    rank = int(np.sum(sv > tol_f))
    sv.setflags(write=False)
    return PairObservability(rank=rank, n=n, singular_values=sv, tol=tol_f, u=u)


def frozen_observability(
    system: StateAffineSystem, u: float, *, tol: float | None = None, check_bounds: bool = True
) -> PairObservability:
    """Observability of the frozen pair (C, A + uB) of (5) at the constant input u.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    u : float
        The constant input; it must lie in [u_min, u_max] unless ``check_bounds=False``.
    tol : float, optional
        Rank threshold (see :func:`pair_observability`).
    check_bounds : bool, optional
        Require u ∈ [u_min, u_max] (the algebraic question makes sense for every real u, the
        control problem only inside the bounds).

    Returns
    -------
    PairObservability
        Of obsv(A + uB, C), with ``u`` recorded.

    Raises
    ------
    ValueError
        If ``system`` is not a StateAffineSystem, or ``u`` is not finite or out of bounds.
    """
    if not isinstance(system, StateAffineSystem):
        raise ValueError(f"system must be a StateAffineSystem; got {type(system).__name__}")
    if check_bounds:
        uf = system.check_input(u, "u")
    else:
        try:
            uf = float(u)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"u must be a real number; got {u!r}") from exc
        if not np.isfinite(uf):
            raise ValueError(f"u must be finite; got {u!r}")
    return pair_observability(system.frozen(uf), system.C, tol=tol, u=uf)


def frozen_rank(system: StateAffineSystem, u: float, *, tol: float | None = None,
                check_bounds: bool = True) -> int:
    """Rank of obsv(A + uB, C), the Kalman observability matrix of the frozen pair (C, A + uB).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    u : float
        The constant input.
    tol : float, optional
        Rank threshold (see :func:`pair_observability`).
    check_bounds : bool, optional
        Require u ∈ [u_min, u_max].

    Returns
    -------
    int
        The rank (n when the frozen pair is observable).

    Raises
    ------
    ValueError
        As :func:`frozen_observability`.
    """
    return frozen_observability(system, u, tol=tol, check_bounds=check_bounds).rank


@dataclass(frozen=True)
class RankScan:
    """Frozen-input observability over a grid of inputs.

    Attributes
    ----------
    u : (m,) array, the inputs (sorted as given)
    rank : (m,) int array
    sigma_min : (m,) array, σ_min(O(u))
    singular_values : (m, n) array
    """

    u: np.ndarray
    rank: np.ndarray
    sigma_min: np.ndarray
    singular_values: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (keys u, rank, sigma_min)."""
        return {"u": self.u.tolist(), "rank": self.rank.tolist(), "sigma_min": self.sigma_min.tolist()}


def rank_scan(
    system: StateAffineSystem,
    u_grid: Iterable[float] | int = 201,
    *,
    tol: float | None = None,
    check_bounds: bool = True,
) -> RankScan:
    """Rank and σ_min of O(u) for u on a grid (default 201 points spanning [u_min, u_max]).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    u_grid : int or iterable of float, optional
        The number of evenly spaced inputs in [u_min, u_max] (≥ 2), or the inputs themselves.
    tol : float, optional
        Rank threshold (see :func:`pair_observability`).
    check_bounds : bool, optional
        Require every input to lie in [u_min, u_max].

    Returns
    -------
    RankScan
        Ranks, σ_min and all singular values along the grid.

    Raises
    ------
    ValueError
        If the grid has fewer than 2 points (as an int) or is empty, or an input is invalid.
    """
    if isinstance(u_grid, (int, np.integer)):
        if int(u_grid) < 2:
            raise ValueError(f"u_grid must be ≥ 2 points or an array of inputs; got {u_grid!r}")
        grid = np.linspace(system.u_min, system.u_max, int(u_grid))
    else:
        grid = as_matrix(list(u_grid), "u_grid", 1)
        if grid.size == 0:
            raise ValueError("u_grid must contain at least one input value")
    res = [frozen_observability(system, float(v), tol=tol, check_bounds=check_bounds) for v in grid]
    sv = np.array([r.singular_values for r in res])
    return RankScan(
        u=np.array(grid, dtype=float),
        rank=np.array([r.rank for r in res], dtype=int),
        sigma_min=sv[:, -1].copy(),
        singular_values=sv,
    )
