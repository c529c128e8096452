"""Observers of the state-affine system (5) as objects, and the coupled closed loop (7).

The observer (6) of the paper is

    ż̂ = A ẑ + u B ẑ + b − K (C ẑ − s),                                                    (6)

with a constant gain K.  designkit carries the gain as a *family* affine in the tuning
parameter α,

    K(α) = K₀ + α K₁,

so that one object describes every member the paper studies: the paper's K' = (α, 2, 0) of
Section 2.2 is K₀ = A'C', K₁ = C' (:meth:`ConstantGainObserver.paper`), derived from A and C,
never typed in; a fixed gain K is K₀ = K, K₁ = 0 (:meth:`ConstantGainObserver.fixed`).

The error ε = ẑ − z then obeys ε̇ = M(u, α) ε with

    M(u, α) = A + u B − K(α) C                                                              (8)

(:meth:`ConstantGainObserver.error_matrix`).  For the paper's family and a skew B, the symmetric
part of M is −α C'C for every u, which is identity (10).

:class:`ClosedLoop` is the coupled system (7): one (problem, law, observer, α), validated once.
It is what the simulator compiles and what the certificates and the report read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem, StateAffineSystem

__all__ = ["Observer", "ConstantGainObserver", "ClosedLoop", "validate_alpha", "validated_gains"]


def validate_alpha(alpha: Any) -> float:
    """α as a float, checked once: a positive finite real number.

    Parameters
    ----------
    alpha : float
        The observer's tuning parameter α of Section 2.2.

    Returns
    -------
    float
        ``alpha`` as a Python float.

    Raises
    ------
    ValueError
        If ``alpha`` is not a real number (booleans and strings included), or is not finite and > 0.

    Examples
    --------
    >>> from designkit.observers import validate_alpha
    >>> validate_alpha(3)
    3.0
    >>> validate_alpha("3")
    Traceback (most recent call last):
    ...
    ValueError: alpha must be a positive finite number; got alpha='3'
    """
    if isinstance(alpha, bool) or not isinstance(alpha, int | float | np.integer | np.floating):
        raise ValueError(f"alpha must be a positive finite number; got alpha={str(alpha)[:40]!r}")
    try:
        a = float(alpha)
    except OverflowError:  # an int too large for a float
        raise ValueError(f"alpha must be a positive finite number; got alpha={str(alpha)[:40]}…") from None
    if not math.isfinite(a) or a <= 0:
        raise ValueError(f"alpha must be a positive finite number; got alpha={alpha!r}")
    return a


@runtime_checkable
class Observer(Protocol):
    """What the simulator, the certificates and the report need of an observer of (5).

    Attributes
    ----------
    kind : str
        A short name of the observer class (``"constant"`` for (6) with a constant gain).
    system : StateAffineSystem
        The system (5) it observes.
    """

    kind: str
    system: StateAffineSystem

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description of the observer (its kind and its parameters)."""
        ...


def _gain_matrix(value: Any, n: int, p: int, name: str) -> np.ndarray:
    """``value`` as a finite, read-only (n, p) float array (a 1-D array is a column when p = 1)."""
    try:
        K = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape ({n}, {p}); got {value!r}") from exc
    if K.ndim == 1 and p == 1:
        K = K.reshape(-1, 1)
    if K.shape != (n, p):
        raise ValueError(f"{name} must have shape ({n}, {p}) for this system; got {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError(f"{name} has non-finite entries (NaN or inf): {K.tolist()}")
    K.setflags(write=False)
    return K


def validated_gains(system: Any, K0: Any, K1: Any) -> tuple[np.ndarray, np.ndarray]:
    """The system checked and the gain parts (K₀, K₁) as finite read-only (n, p) arrays.

    The one validation shared by the gain families K₀ + αK₁ (:class:`ConstantGainObserver`) and
    K₀ + uK₁ (:class:`~designkit.observers.input_affine.InputAffineObserver`).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5) the gain belongs to.
    K0 : (n, p) array_like
        The constant part of the gain.
    K1 : (n, p) array_like
        The part multiplied by the parameter (α or the input u).

    Returns
    -------
    (ndarray, ndarray)
        K₀ and K₁, read-only.

    Raises
    ------
    ValueError
        If ``system`` is not a StateAffineSystem, or K₀ or K₁ has the wrong shape or a non-finite
        entry.
    """
    if not isinstance(system, StateAffineSystem):
        raise ValueError(f"system must be a StateAffineSystem; got {type(system).__name__}")
    n, p = system.n, system.p
    return _gain_matrix(K0, n, p, "K0"), _gain_matrix(K1, n, p, "K1")


@dataclass(frozen=True, eq=False)
class ConstantGainObserver:
    """The Luenberger-type observer (6) with the gain family K(α) = K₀ + α K₁.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5) being observed.
    K0 : (n, p) array_like
        The α-independent part of the gain.
    K1 : (n, p) array_like
        The part of the gain proportional to α (zero for a fixed gain).
    name : str, optional
        What the family is (``"paper"`` for K' = (α, 2, 0), ``"fixed"`` for a given K).

    Raises
    ------
    ValueError
        If K₀ or K₁ has the wrong shape or a non-finite entry.
    """

    system: StateAffineSystem
    K0: np.ndarray
    K1: np.ndarray
    name: str = "constant gain"
    kind: str = "constant"

    def __post_init__(self) -> None:
        K0, K1 = validated_gains(self.system, self.K0, self.K1)
        object.__setattr__(self, "K0", K0)
        object.__setattr__(self, "K1", K1)

    @classmethod
    def paper(cls, system: StateAffineSystem) -> ConstantGainObserver:
        """The paper's family K(α) = (α I + A') C', i.e. K₀ = A'C', K₁ = C' (Section 2.2).

        For the drone (C = e₁', A = 2 e₁₂) this is K' = (α, 2, 0), and K C = A' + α e₁₁ as used in
        Section 3.1.

        Parameters
        ----------
        system : StateAffineSystem
            The system (5).

        Returns
        -------
        ConstantGainObserver
            The family, named ``"paper"``.

        Examples
        --------
        The drone's gain at α = 3 is K' = (3, 2, 0), and the symmetric part of A + uB − KC is
        −α e₁₁ for every u (identity (10)):

        >>> from designkit.observers import ConstantGainObserver
        >>> from designkit.problems import drone
        >>> obs = ConstantGainObserver.paper(drone().system)
        >>> obs.at(3.0).ravel()
        array([3., 2., 0.])
        >>> M = obs.error_matrix(0.0, 3.0)
        >>> (M + M.T) / 2
        array([[-3.,  0.,  0.],
               [ 0.,  0.,  0.],
               [ 0.,  0.,  0.]])
        """
        return cls(system, system.A.T @ system.C.T, system.C.T.copy(), name="paper")

    @classmethod
    def fixed(cls, system: StateAffineSystem, K: Any) -> ConstantGainObserver:
        """A gain K that does not depend on α (K₀ = K, K₁ = 0).

        Parameters
        ----------
        system : StateAffineSystem
            The system (5).
        K : (n, p) array_like
            The gain.

        Returns
        -------
        ConstantGainObserver
            The family, named ``"fixed"``.
        """
        K0 = _gain_matrix(K, system.n, system.p, "K")
        return cls(system, K0, np.zeros_like(K0), name="fixed")

    @property
    def depends_on_alpha(self) -> bool:
        """Whether K₁ ≠ 0, i.e. whether α tunes this gain."""
        return bool(np.any(self.K1 != 0.0))

    def at(self, alpha: float) -> np.ndarray:
        """The gain K(α) = K₀ + α K₁, shape (n, p).

        Parameters
        ----------
        alpha : float
            The tuning parameter α > 0.

        Returns
        -------
        ndarray
            K(α), read-only.
        """
        K = self.K0 + validate_alpha(alpha) * self.K1
        K.setflags(write=False)
        return K

    def error_matrix(self, u: float, alpha: float) -> np.ndarray:
        """M(u, α) = A + u B − K(α) C, the matrix of the error dynamics ε̇ = M ε of (8).

        Parameters
        ----------
        u : float
            A frozen input value.
        alpha : float
            The tuning parameter α > 0.

        Returns
        -------
        ndarray
            M(u, α), shape (n, n).
        """
        s = self.system
        return s.A + float(u) * s.B - self.at(alpha) @ s.C

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: kind, name, K₀ and K₁ as nested lists."""
        return {"kind": self.kind, "name": self.name, "K0": self.K0.tolist(), "K1": self.K1.tolist()}


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The coupled closed loop (7): plant (5), feedback u = λ(ẑ), observer (6) at one α.

        ż̂ = A ẑ + λ(ẑ) B ẑ + b − K(α) C (ẑ − z),
        ż  = A z + λ(ẑ) B z + b.                                                           (7)

    Parameters
    ----------
    problem : Problem
        The problem (system, target, feedback coordinates).
    law : FeedbackLaw
        The feedback λ, read on ``problem.feedback_indices`` of ẑ.
    observer : Observer
        The observer (a :class:`ConstantGainObserver` for (6)).
    alpha : float
        The observer's tuning parameter α > 0, validated here once.

    Raises
    ------
    ValueError
        If an argument has the wrong type, α is not positive and finite, the observer observes
        another system, or the law's u_max differs from the problem's.
    """

    problem: Problem
    law: FeedbackLaw
    observer: Observer
    alpha: float

    def __post_init__(self) -> None:
        if not isinstance(self.problem, Problem):
            raise ValueError(f"problem must be a designkit Problem; got {type(self.problem).__name__}")
        if not isinstance(self.law, FeedbackLaw):
            raise ValueError(f"law must be a designkit FeedbackLaw; got {type(self.law).__name__}")
        if not isinstance(self.observer, Observer):
            raise ValueError(f"observer must be a designkit Observer; got {type(self.observer).__name__}")
        if self.observer.system is not self.problem.system:
            raise ValueError("the observer observes another system than the problem's")
        if not math.isclose(self.law.u_max, self.problem.system.u_max, rel_tol=1e-12):
            raise ValueError(
                f"law.u_max = {self.law.u_max:g} differs from the problem's u_max = "
                f"{self.problem.system.u_max:g}"
            )
        object.__setattr__(self, "alpha", validate_alpha(self.alpha))

    @classmethod
    def paper(cls, problem: Problem, law: FeedbackLaw, alpha: float) -> ClosedLoop:
        """The loop (7) with the paper's gain family K' = (α, 2, 0) (:meth:`ConstantGainObserver.paper`).

        Parameters
        ----------
        problem : Problem
            The problem.
        law : FeedbackLaw
            The feedback law.
        alpha : float
            α > 0.

        Returns
        -------
        ClosedLoop
        """
        return cls(problem, law, ConstantGainObserver.paper(problem.system), alpha)

    @property
    def system(self) -> StateAffineSystem:
        """The system (5) of the problem."""
        return self.problem.system

    @property
    def K(self) -> np.ndarray:
        """The gain K(α) used by this loop (constant-gain observers only), shape (n, p)."""
        if not isinstance(self.observer, ConstantGainObserver):
            raise TypeError(f"a {self.observer.kind!r} observer has no constant gain")
        return self.observer.at(self.alpha)

    def error_matrix(self, u: float) -> np.ndarray:
        """M(u) = A + u B − K(α) C of (8) at this loop's α (constant-gain observers only).

        Parameters
        ----------
        u : float
            A frozen input value.

        Returns
        -------
        ndarray
            M(u), shape (n, n).
        """
        if not isinstance(self.observer, ConstantGainObserver):
            raise TypeError(f"a {self.observer.kind!r} observer has no constant error matrix")
        return self.observer.error_matrix(u, self.alpha)
