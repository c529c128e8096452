"""The Kalman-like observer of a state-affine system (Bornard–Couenne–Celle; Besançon–Hammouri).

For the system (5), ż = A(u) z + b(u), s = C z with A(u) = A + u B and b(u) = b + u b_u, the
observer is

    ż̂ = A(u) ẑ + b(u) − S⁻¹ C' (C ẑ − s),                                                (K1)
    Ṡ  = −θ S − A(u)' S − S A(u) + C' C,     S(0) = S₀ ≻ 0,                              (K2)

with a forgetting rate θ > 0.  Its error ε = ẑ − z obeys ε̇ = (A(u) − S⁻¹C'C) ε, and

    d/dt (ε' S ε) = −θ ε' S ε − |C ε|²                                                    (K3)

for *every* input u(·) (checked exactly by ``proofs/p6a_kalman_identity.py``): ε'Sε decays at
rate θ whatever the input, and |ε|² ≤ ε'Sε / λ_min(S).  So the error converges exactly as long
as S stays bounded below — which holds when the applied input is *regularly persistent*
(a uniform lower bound on the observability Gramian over windows), and fails where the input
makes (C, A(u)) unobservable for long: S then loses rank (its unobservable directions decay like
e^{−θt}).  That is the whole point of the switched design (:mod:`designkit.observers.switched`),
and the reason the simulator records λ_min(S) and cond(S) along the loop.

Which matrix is integrated.  The simulator integrates S itself (its n(n+1)/2 upper-triangle
entries, row-major) and solves S w = C'(Cẑ − s) by a Cholesky factorization unrolled in the
generated kernel, rather than P = S⁻¹ with the Riccati form Ṗ = θP + A(u)P + PA(u)' − PC'CP:
(K2) is linear in S, so S stays bounded (‖S(t)‖ ≤ e^{(2‖A(u)‖−θ)t}‖S₀‖ + …), the identity (K3)
is stated in S, and λ_min(S) is read off directly; P instead grows like e^{θt} in an
unobservable direction, i.e. exactly when the run matters, and its quadratic term makes the
field stiff there.  A Cholesky pivot that is not positive (S numerically indefinite) gives a
NaN, and the trajectory stops with the status ``non_finite`` — never silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from designkit.systems import StateAffineSystem

__all__ = ["KalmanLikeObserver", "validate_theta", "validate_spd", "sym_to_vec", "vec_to_sym", "n_sym"]


def n_sym(n: int) -> int:
    """The number n(n+1)/2 of independent entries of a symmetric n × n matrix.

    Parameters
    ----------
    n : int
        The dimension.

    Returns
    -------
    int
    """
    return n * (n + 1) // 2


def sym_to_vec(S: np.ndarray) -> np.ndarray:
    """The upper-triangle entries of symmetric matrices, row-major: S₀₀, S₀₁, …, S₀ₙ₋₁, S₁₁, ….

    Parameters
    ----------
    S : (..., n, n) ndarray
        Symmetric matrices.

    Returns
    -------
    ndarray
        Shape (..., n(n+1)/2).
    """
    S = np.asarray(S, float)
    i, j = np.triu_indices(S.shape[-1])
    return S[..., i, j]


def vec_to_sym(v: np.ndarray, n: int) -> np.ndarray:
    """The inverse of :func:`sym_to_vec`.

    Parameters
    ----------
    v : (..., n(n+1)/2) ndarray
        Upper-triangle entries, row-major.
    n : int
        The dimension.

    Returns
    -------
    ndarray
        Symmetric matrices, shape (..., n, n).
    """
    v = np.asarray(v, float)
    i, j = np.triu_indices(n)
    S = np.zeros(v.shape[:-1] + (n, n))
    S[..., i, j] = v
    S[..., j, i] = v
    return S


def validate_theta(theta: Any) -> float:
    """θ of (K2) as a float: a positive finite real number.

    Parameters
    ----------
    theta : float
        The forgetting rate θ > 0.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If ``theta`` is not a real number, not finite, or ≤ 0.
    """
    if isinstance(theta, bool) or not isinstance(theta, int | float | np.integer | np.floating):
        raise ValueError(f"theta must be a positive finite number; got theta={str(theta)[:40]!r}")
    t = float(theta)
    if not math.isfinite(t) or t <= 0:
        raise ValueError(f"theta must be a positive finite number; got theta={theta!r}")
    return t


def validate_spd(value: Any, n: int, name: str = "S0") -> np.ndarray:
    """A symmetric positive definite n × n matrix, checked (a scalar c > 0 means c I).

    Parameters
    ----------
    value : float or (n, n) array_like
        The matrix (or the scale of the identity).
    n : int
        The dimension.
    name : str
        The argument's name in error messages.

    Returns
    -------
    ndarray
        The matrix, read-only, exactly symmetric.

    Raises
    ------
    ValueError
        If it is not numeric, of the wrong shape, non-finite, not symmetric (relative 1e-12), or
        not positive definite (a Cholesky factorization fails).
    """
    try:
        S = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a symmetric positive definite ({n}, {n}) matrix; got "
                         f"{str(value)[:60]!r}") from exc
    if S.ndim == 0:
        S = float(S) * np.eye(n)
    if S.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}); got {S.shape}")
    if not np.all(np.isfinite(S)):
        raise ValueError(f"{name} has non-finite entries (NaN or inf)")
    scale = max(1.0, float(np.max(np.abs(S))))
    if np.max(np.abs(S - S.T)) > 1e-12 * scale:
        raise ValueError(f"{name} must be symmetric; got {S.tolist()}")
    S = 0.5 * (S + S.T)
    try:
        np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        lam = float(np.min(np.linalg.eigvalsh(S)))
        raise ValueError(f"{name} must be positive definite; its smallest eigenvalue is {lam:.3g}") from None
    S.setflags(write=False)
    return S


@dataclass(frozen=True, eq=False)
class KalmanLikeObserver:
    """The Kalman-like observer (K1)–(K2) of a state-affine system (5).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5) being observed.
    theta : float
        The forgetting rate θ > 0 of (K2) (the rate of (K3)).
    S0 : float or (n, n) array_like
        S(0) ≻ 0 (a number c > 0 means c I); default I.

    Raises
    ------
    ValueError
        If ``system`` is not a StateAffineSystem, θ is not positive and finite, or S0 is not
        symmetric positive definite.

    Examples
    --------
    >>> from designkit.observers import KalmanLikeObserver
    >>> from designkit.problems import rotor
    >>> obs = KalmanLikeObserver(rotor().system, theta=1.0)
    >>> obs.S0.tolist()
    [[1.0, 0.0], [0.0, 1.0]]
    >>> KalmanLikeObserver(rotor().system, theta=0.0)
    Traceback (most recent call last):
    ...
    ValueError: theta must be a positive finite number; got theta=0.0
    """

    system: StateAffineSystem
    theta: float = 1.0
    S0: Any = 1.0
    name: str = "Kalman-like"
    kind: str = "kalman"

    def __post_init__(self) -> None:
        if not isinstance(self.system, StateAffineSystem):
            raise ValueError(f"system must be a StateAffineSystem; got {type(self.system).__name__}")
        object.__setattr__(self, "theta", validate_theta(self.theta))
        object.__setattr__(self, "S0", validate_spd(self.S0, self.system.n, "S0"))

    @property
    def depends_on_alpha(self) -> bool:
        """False: the observer has no α (its gain S⁻¹C' is a state)."""
        return False

    @property
    def n_extra(self) -> int:
        """The number n(n+1)/2 of observer states beyond ẑ (the entries of S)."""
        return n_sym(self.system.n)

    def A_u(self, u: float) -> np.ndarray:
        """A(u) = A + u B.

        Parameters
        ----------
        u : float
            An input value.

        Returns
        -------
        ndarray
            (n, n).
        """
        s = self.system
        return s.A + float(u) * s.B

    def riccati_rhs(self, S: np.ndarray, u: float) -> np.ndarray:
        """Ṡ = −θ S − A(u)' S − S A(u) + C' C, the right-hand side of (K2).

        Parameters
        ----------
        S : (n, n) ndarray
            The current S.
        u : float
            The input.

        Returns
        -------
        ndarray
            (n, n).
        """
        Au = self.A_u(u)
        C = self.system.C
        return -self.theta * S - Au.T @ S - S @ Au + C.T @ C

    def correction(self, S: np.ndarray, innovation: np.ndarray) -> np.ndarray:
        """S⁻¹ C' (C ẑ − s), the correction term of (K1).

        Parameters
        ----------
        S : (n, n) ndarray
            The current S (positive definite).
        innovation : (p,) ndarray
            C ẑ − s.

        Returns
        -------
        ndarray
            (n,).
        """
        return np.linalg.solve(S, self.system.C.T @ np.asarray(innovation, float))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: kind, name, θ and S(0)."""
        return {"kind": self.kind, "name": self.name, "theta": self.theta, "S0": self.S0.tolist()}
