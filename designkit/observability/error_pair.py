"""Observability of the error pair of the proof, (C, A − A' + uB − α e₁₁), Section 3.1.

The error ε = ẑ − z of an observer (6) with gain K obeys, at a frozen input, ε̇ = (A + uB − KC) ε
(8).  With the paper's gain family K(α) = (αI + A')C' (``ConstantGainObserver.paper(system)``)
and the drone, KC = A' + α e₁₁, so the matrix is A − A' + uB − α e₁₁.  LaSalle's argument after
(10) needs this pair to be observable at u = u_max (local stability) and at u = −u_max
(Section 3.2).

Output injection does not change observability — the rows of obsv(A + uB − KC, C) span the same
space as those of obsv(A + uB, C) — so the error pair is observable at u exactly when the frozen
pair (C, A + uB) is; the numbers below are computed from the error matrix itself, with the
eigenvalues of A + uB − KC (all with negative real part when the pair is observable and (10)
holds).

The observer is passed in as an object (anything with ``system`` and ``error_matrix(u, α)``,
e.g. :class:`designkit.observers.ConstantGainObserver`): this module sits below the observers
in the pipeline and does not import them.  A bare system stands for the paper's family, whose
K₀ = A'C', K₁ = C' come from the exact derivation :func:`designkit.symbolic.gain_family` (the
twin of ``ConstantGainObserver.paper``, tested equal to it) — not from a copy of the formula.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from designkit.observability.frozen import PairObservability, pair_observability
from designkit.symbolic.identities import gain_family
from designkit.systems import StateAffineSystem

__all__ = ["ErrorPairObservability", "ErrorMatrixFamily", "error_pair_observability"]


@runtime_checkable
class ErrorMatrixFamily(Protocol):
    """What the error-pair analysis needs of an observer of (5): its system and M(u, α) of (8).

    Attributes
    ----------
    system : StateAffineSystem
        The system (5) observed.
    """

    system: StateAffineSystem

    def error_matrix(self, u: float, alpha: float) -> np.ndarray:
        """M(u, α) = A + uB − K(α)C, the matrix of ε̇ = M ε (8).

        Parameters
        ----------
        u : float
            A frozen input value.
        alpha : float
            The tuning parameter α > 0.

        Returns
        -------
        ndarray
            The (n, n) matrix M(u, α).
        """
        ...


@dataclass(frozen=True)
class ErrorPairObservability:
    """Observability of (C, A + uB − KC) at one input.

    Parameters
    ----------
    u : float
        The frozen input value.
    alpha : float
        The observer's tuning parameter α.
    pair : PairObservability
        Rank and singular values of obsv(A + uB − KC, C).
    eigenvalues : (n,) complex ndarray
        The eigenvalues of A + uB − KC.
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
        """JSON-ready form.

        Returns
        -------
        dict
            Keys ``u``, ``alpha``, ``rank``, ``observable``, ``sigma_min``,
            ``max_real_eigenvalue`` and ``eigenvalues`` (pairs [Re, Im]).
        """
        return {
            "u": self.u,
            "alpha": self.alpha,
            "rank": self.pair.rank,
            "observable": self.pair.observable,
            "sigma_min": self.pair.sigma_min,
            "max_real_eigenvalue": self.max_real_part,
            "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues],
        }


@dataclass(frozen=True, eq=False)
class _PaperFamily:
    """K(α) = K₀ + αK₁ with K₀ = A'C', K₁ = C' from the exact :func:`gain_family`, as floats."""

    system: StateAffineSystem
    K0: np.ndarray
    K1: np.ndarray

    @classmethod
    def of(cls, system: StateAffineSystem) -> _PaperFamily:
        K0, K1 = gain_family(system)
        return cls(system, np.array(K0.tolist(), dtype=float), np.array(K1.tolist(), dtype=float))

    def error_matrix(self, u: float, alpha: float) -> np.ndarray:
        if isinstance(alpha, bool) or not isinstance(alpha, int | float | np.integer | np.floating):
            raise ValueError(f"alpha must be a positive finite number; got alpha={alpha!r}")
        a = float(alpha)
        if not math.isfinite(a) or a <= 0:
            raise ValueError(f"alpha must be a positive finite number; got alpha={alpha!r}")
        s = self.system
        return s.A + float(u) * s.B - (self.K0 + a * self.K1) @ s.C


def error_pair_observability(
    observer: ErrorMatrixFamily | StateAffineSystem, alpha: float,
    u_values: Sequence[float] | None = None,
) -> list[ErrorPairObservability]:
    """Rank, σ_min and eigenvalues of the error pair (C, A + uB − K(α)C) of (8) at each input u.

    Parameters
    ----------
    observer : ErrorMatrixFamily or StateAffineSystem
        The observer (6), e.g. ``ConstantGainObserver.paper(system)``; it supplies ``system`` and
        M(u, α) = ``error_matrix(u, alpha)``.  A bare system (5) means the paper's family
        K(α) = (αI + A')C' (Section 2.2; K' = (α, 2, 0) for the drone).
    alpha : float
        The tuning parameter α > 0 (validated by the observer).
    u_values : sequence of float, optional
        The frozen inputs, each within [u_min, u_max]; default (u_min, u_max) = ±u_max.

    Returns
    -------
    list of ErrorPairObservability
        One entry per input, in the order given.

    Raises
    ------
    ValueError
        If ``observer`` is neither an observer object nor a system, if ``alpha`` is not a
        positive finite number, or if an input is outside the bounds.
    """
    if isinstance(observer, StateAffineSystem):
        observer = _PaperFamily.of(observer)
    if not isinstance(observer, ErrorMatrixFamily) or not isinstance(observer.system, StateAffineSystem):
        raise ValueError("observer must be an observer of (5) with .system and .error_matrix(u, alpha) "
                         f"(e.g. ConstantGainObserver.paper(system)); got {type(observer).__name__}")
    system = observer.system
    us = (system.u_min, system.u_max) if u_values is None else tuple(u_values)
    out = []
    for u in us:
        uf = system.check_input(u, "u")
        M = np.asarray(observer.error_matrix(uf, alpha), dtype=float)
        out.append(ErrorPairObservability(
            u=uf, alpha=float(alpha), pair=pair_observability(M, system.C, u=uf),
            eigenvalues=np.linalg.eigvals(M),
        ))
    return out
