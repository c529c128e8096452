"""Observability of the error pair of the proof, (C, A − A' + uB − α e₁₁), Section 3.1.

With the paper's gain K = (αI + A')C' (:func:`designkit.observers.paper_gain`) the error
dynamics of (8) at a frozen input are ε̇ = (A + uB − KC) ε; for the drone KC = A' + α e₁₁, so
the matrix is A − A' + uB − α e₁₁.  LaSalle's argument after (10) needs this pair to be
observable at u = u_max (local stability) and at u = −u_max (Section 3.2).

Output injection does not change observability — the rows of obsv(A + uB − KC, C) span the same
space as those of obsv(A + uB, C) — so the error pair is observable at u exactly when the frozen
pair (C, A + uB) is; the numbers below are computed from the error matrix itself, with the
eigenvalues of A + uB − KC (all with negative real part when the pair is observable and (10)
holds).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from designkit.observability.frozen import PairObservability, pair_observability
from designkit.observers.gains import observer_error_matrix, paper_gain
from designkit.systems import StateAffineSystem

__all__ = ["ErrorPairObservability", "error_pair_observability"]


@dataclass(frozen=True)
class ErrorPairObservability:
    """Observability of (C, A + uB − KC) at one input.

    Attributes
    ----------
    u, alpha : float
    pair : PairObservability of obsv(A + uB − KC, C)
    eigenvalues : (n,) complex, of A + uB − KC
    """

    u: float
    alpha: float
    pair: PairObservability
    eigenvalues: np.ndarray

    @property
    def max_real_part(self) -> float:
        """max Re λ(A + uB − KC); negative means the frozen error dynamics are stable."""
        return float(np.max(self.eigenvalues.real))

    def to_dict(self) -> dict[str, Any]:
        return {
            "u": self.u,
            "alpha": self.alpha,
            "rank": self.pair.rank,
            "observable": self.pair.observable,
            "sigma_min": self.pair.sigma_min,
            "max_real_eigenvalue": self.max_real_part,
            "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues],
        }


def error_pair_observability(
    system: StateAffineSystem, alpha: float, u_values: Sequence[float] | None = None
) -> list[ErrorPairObservability]:
    """Rank, σ_min and eigenvalues for (C, A + uB − KC), K = (αI + A')C', at each u (default ±u_max)."""
    if not isinstance(system, StateAffineSystem):
        raise ValueError(f"system must be a StateAffineSystem; got {type(system).__name__}")
    K = paper_gain(system, alpha)
    us = (system.u_min, system.u_max) if u_values is None else tuple(u_values)
    out = []
    for u in us:
        uf = system.check_input(u, "u")
        M = observer_error_matrix(system, K, uf)
        out.append(ErrorPairObservability(
            u=uf, alpha=float(alpha), pair=pair_observability(M, system.C, u=uf),
            eigenvalues=np.linalg.eigvals(M),
        ))
    return out
