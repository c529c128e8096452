"""An observer of (5) whose gain is affine in the applied input: K(u) = K₀ + u K₁.

For ż = A z + u (B z + b_u) + b, s = C z, the observer

    dẑ/dt = A ẑ + u (B ẑ + b_u) + b − K(u) (C ẑ − s),      K(u) = K₀ + u K₁,

has the error ε = ẑ − z with ε̇ = M(u) ε, M(u) = A + u B − K(u) C, for whatever input u is applied
(the observer reads the same u as the plant).  The family :meth:`InputAffineObserver.dissipative`
is the paper's construction K = (αI + A')C' of Section 2.2 with the input's part added,

    K(u) = (A + u B)'C' + α C',   i.e.   K₀ = A'C' + αC',   K₁ = B'C'.

For Brivadis & Sacchelli's oscillator (z = (x₁, x₂, y), C = e₃') this is L(u) = (0, u, α), and
M(u) = skew − α e₃₃ for every u, so ½ d/dt ‖ε‖² = −α ε₃² ≤ 0: ‖ε‖ is non-increasing whatever the
input, observable or not.  :meth:`InputAffineObserver.dissipativity` certifies that exactly: the
symmetric part sym M(u) = S₀ + u S₁ is computed in rational arithmetic, and sym M(u) ≼ 0 for
*every* real u holds iff S₁ = 0 and S₀ ≼ 0 (an affine matrix function that is negative
semidefinite on all of ℝ has no u-part: v'S₁v ≠ 0 for some v would make v'S(u)v > 0 for large
‖u‖ of the right sign); S₀ ≼ 0 is decided by the signs of all principal minors of −S₀.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from designkit.claims import ClaimResult
from designkit.observers.constant_gain import validate_alpha, validated_gains
from designkit.systems import StateAffineSystem

__all__ = ["InputAffineObserver", "Dissipativity"]


def _exact(a: np.ndarray) -> sp.Matrix:
    """A float array as the exact rational matrix of its binary values."""
    a2 = np.atleast_2d(a)
    return sp.Matrix([[sp.Rational(float(v)) for v in row] for row in a2])


@dataclass(frozen=True)
class Dissipativity:
    """The exact check that sym(A + uB − K(u)C) ≼ 0 for every real u (module docstring).

    Attributes
    ----------
    holds : bool
        S₁ = 0 and S₀ ≼ 0: ½ d/dt ‖ε‖² = ε'S₀ε ≤ 0 for every input.
    S0, S1 : sympy.Matrix
        sym M(u) = S₀ + u S₁, exact.
    rate_form : sympy.Expr
        ε'S₀ε, the exact ½ d/dt ‖ε‖² (for the oscillator −α ε₃²).
    min_principal_minor : sympy.Rational
        The smallest principal minor of −S₀ (≥ 0 when S₀ ≼ 0).
    reasons : tuple of str
        Why it fails, when it does.
    """

    holds: bool
    S0: sp.Matrix
    S1: sp.Matrix
    rate_form: sp.Expr
    min_principal_minor: sp.Expr
    reasons: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready evidence (exact entries as strings)."""
        return {
            "holds": self.holds,
            "S0": [[str(v) for v in row] for row in self.S0.tolist()],
            "S1": [[str(v) for v in row] for row in self.S1.tolist()],
            "half_d_dt_eps_sq": str(self.rate_form),
            "min_principal_minor_of_minus_S0": str(self.min_principal_minor),
            "reasons": list(self.reasons),
        }


@dataclass(frozen=True, eq=False)
class InputAffineObserver:
    """The observer of (5) with the input-affine gain K(u) = K₀ + u K₁ (module docstring).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5) being observed.
    K0 : (n, p) array_like
        The input-independent part of the gain.
    K1 : (n, p) array_like
        The part of the gain proportional to the applied input u.
    alpha : float or None, optional
        The α the family was built with (recorded; it is already inside K₀).
    name : str, optional
        What the family is (``"dissipative"`` for :meth:`dissipative`).

    Raises
    ------
    ValueError
        If K₀ or K₁ has the wrong shape or a non-finite entry, or ``system`` is not a
        StateAffineSystem.
    """

    system: StateAffineSystem
    K0: np.ndarray
    K1: np.ndarray
    alpha: float | None = None
    name: str = "input-affine gain"
    kind: str = "input_affine"

    def __post_init__(self) -> None:
        K0, K1 = validated_gains(self.system, self.K0, self.K1)
        object.__setattr__(self, "K0", K0)
        object.__setattr__(self, "K1", K1)
        if self.alpha is not None:
            object.__setattr__(self, "alpha", validate_alpha(self.alpha))

    @classmethod
    def dissipative(cls, system: StateAffineSystem, alpha: float = 1.0) -> InputAffineObserver:
        """K(u) = (A + uB)'C' + αC': K₀ = A'C' + αC', K₁ = B'C' (the oscillator's L(u) = (0, u, α)).

        Parameters
        ----------
        system : StateAffineSystem
            The system (5).
        alpha : float, optional
            α > 0 (default 1, Brivadis & Sacchelli's value).

        Returns
        -------
        InputAffineObserver
            The family, named ``"dissipative"`` (whether it *is* dissipative for this system is
            what :meth:`dissipativity` decides).

        Raises
        ------
        ValueError
            If α is not positive and finite.

        Examples
        --------
        >>> from designkit.observers.input_affine import InputAffineObserver
        >>> from designkit.problems.oscillator import oscillator
        >>> obs = InputAffineObserver.dissipative(oscillator().system, alpha=1.0)
        >>> obs.at(0.5).ravel()
        array([0. , 0.5, 1. ])
        >>> obs.dissipativity().rate_form
        -eps3**2
        """
        a = validate_alpha(alpha)
        s = system
        return cls(s, s.A.T @ s.C.T + a * s.C.T, s.B.T @ s.C.T, alpha=a, name="dissipative")

    @property
    def depends_on_alpha(self) -> bool:
        """False: α, if any, is inside K₀; the gain varies with the input instead."""
        return False

    def at(self, u: float) -> np.ndarray:
        """The gain K(u) = K₀ + u K₁, shape (n, p).

        Parameters
        ----------
        u : float
            The applied input (any finite real; the observer does not need u in the range).

        Returns
        -------
        ndarray
            K(u), read-only.

        Raises
        ------
        ValueError
            If ``u`` is not a finite real number.
        """
        uf = _finite(u, "u")
        K = self.K0 + uf * self.K1
        K.setflags(write=False)
        return K

    def error_matrix(self, u: float) -> np.ndarray:
        """M(u) = A + u B − K(u) C, the error dynamics ε̇ = M(u) ε.

        Parameters
        ----------
        u : float
            The applied input.

        Returns
        -------
        ndarray
            M(u), shape (n, n).

        Raises
        ------
        ValueError
            If ``u`` is not a finite real number.
        """
        s = self.system
        uf = _finite(u, "u")
        return s.A + uf * s.B - self.at(uf) @ s.C

    def dissipativity(self) -> Dissipativity:
        """Decide exactly whether sym M(u) ≼ 0 for every real u (module docstring).

        Returns
        -------
        Dissipativity
            S₀, S₁, the form ε'S₀ε and the verdict with its reasons.
        """
        s = self.system
        u = sp.Symbol("u", real=True)
        A, B, C = _exact(s.A), _exact(s.B), _exact(s.C)
        K0, K1 = _exact(self.K0), _exact(self.K1)
        M = A + u * B - (K0 + u * K1) * C
        S = ((M + M.T) / 2).applyfunc(sp.expand)
        S1 = S.applyfunc(lambda e: sp.expand(e).coeff(u, 1))
        S0 = S.applyfunc(lambda e: sp.expand(e).coeff(u, 0))
        if (S - S0 - u * S1).applyfunc(sp.expand) != sp.zeros(*S.shape):  # pragma: no cover
            raise AssertionError("sym M(u) is not affine in u")
        eps = sp.Matrix(sp.symbols(f"eps1:{s.n + 1}", real=True))
        form = sp.expand((eps.T * S0 * eps)[0, 0])
        n = s.n
        minors = [(-S0).extract(list(ix), list(ix)).det()
                  for k in range(1, n + 1) for ix in itertools.combinations(range(n), k)]
        mn = min(minors)
        reasons = []
        if S1 != sp.zeros(n, n):
            reasons.append("sym M(u) depends on u (S₁ ≠ 0): it is indefinite for large ‖u‖")
        if mn < 0:
            reasons.append(f"S₀ is not negative semidefinite (a principal minor of −S₀ is {mn})")
        return Dissipativity(holds=not reasons, S0=S0, S1=S1, rate_form=form,
                             min_principal_minor=mn, reasons=tuple(reasons))

    def dissipativity_claim(self) -> ClaimResult:
        """The dissipativity of the error dynamics for every u as a checked claim.

        Returns
        -------
        ClaimResult
            ``observer_dissipative_every_u``: PASS when :meth:`dissipativity` holds (margin ∞,
            an exact identity), FAIL with the reasons otherwise.
        """
        t0 = time.perf_counter()
        d = self.dissipativity()
        return ClaimResult(
            id="observer_dissipative_every_u",
            statement=("sym(A + uB − K(u)C) ≼ 0 for every real u with K(u) = K₀ + uK₁, so ½ d/dt ‖ε‖² = "
                       f"{d.rate_form} ≤ 0 and ‖ε‖ is non-increasing whatever input is applied"),
            method=("exact rational arithmetic (sympy): sym M(u) = S₀ + uS₁ with S₁ = 0, and every principal "
                    "minor of −S₀ ≥ 0"),
            status="PASS" if d.holds else "FAIL",
            evidence=d.to_dict(),
            margin=(float("inf") if d.holds
                    else float(d.min_principal_minor) if d.min_principal_minor < 0 else -1.0),
            section="Brivadis & Sacchelli, switching technique: the dissipative observer",
            duration_s=time.perf_counter() - t0,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: kind, name, K₀, K₁ (K(u) = K₀ + uK₁) and α."""
        return {"kind": self.kind, "name": self.name, "K0": self.K0.tolist(), "K1": self.K1.tolist(),
                "alpha": self.alpha, "gain": "K(u) = K0 + u K1"}


def _finite(u: Any, name: str) -> float:
    if isinstance(u, bool) or not isinstance(u, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a finite real number; got {name}={str(u)[:40]!r}")
    uf = float(u)
    if not np.isfinite(uf):
        raise ValueError(f"{name} must be a finite real number; got {name}={u!r}")
    return uf
