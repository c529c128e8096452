"""The singular input set of (5): the real u at which the frozen pair (C, A + uB) loses rank.

With the symbolic observability matrix O(u) = [C; C(A + uB); …; C(A + uB)^{n−1}] (entries
polynomials in u with rational coefficients), the pair is unobservable at u exactly when every
maximal (n × n) minor of O(u) vanishes at u.  Hence

* if every maximal minor is the zero polynomial, the pair is unobservable for every u
  (``never_observable``);
* otherwise the singular set is the set of real roots of g(u) = gcd of the maximal minors
  (a finite set, possibly empty).

For the drone, O(u) = [[1, 0, 0], [0, 2, 0], [0, 0, 2u]], det O(u) = 4u and the set is {0}.

The float entries of A, B, C are read as the rationals they denote (``sympy.nsimplify`` with
``rational=True``: 0.1 → 1/10), so the arithmetic is exact.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from designkit.systems import StateAffineSystem

__all__ = ["SingularInputs", "singular_inputs", "symbolic_observability_matrix"]

U = sp.Symbol("u", real=True)


def _rational_matrix(M: np.ndarray) -> sp.Matrix:
    return sp.Matrix(
        M.shape[0], M.shape[1], [sp.nsimplify(float(v), rational=True) for v in M.ravel()]
    )


def symbolic_observability_matrix(system: StateAffineSystem, u: sp.Symbol = U) -> sp.Matrix:
    """O(u) = [C; C(A + uB); …; C(A + uB)^{n−1}] with exact rational entries, polynomial in u."""
    if not isinstance(system, StateAffineSystem):
        raise ValueError(f"system must be a StateAffineSystem; got {type(system).__name__}")
    A, B, C = (_rational_matrix(M) for M in (system.A, system.B, system.C))
    M = A + u * B
    rows = [C]
    for _ in range(system.n - 1):
        rows.append(sp.expand(rows[-1] * M))
    return sp.Matrix.vstack(*rows)


@dataclass(frozen=True)
class SingularInputs:
    """The real inputs at which the frozen pair (C, A + uB) is not observable.

    Attributes
    ----------
    values : tuple of float
        The real singular inputs, sorted ascending (all of ℝ, not only [u_min, u_max]).
    exact : tuple of sympy numbers
        The same roots, exact (rationals or ``CRootOf`` algebraic numbers).
    never_observable : bool
        True when (C, A + uB) is unobservable for every u; then ``values`` is empty and the set is
        all of ℝ.
    generic_rank : int
        Rank of O(u) over the field ℚ(u) (n unless ``never_observable``).
    gcd : sympy expression
        g(u), the gcd of the maximal minors (0 when ``never_observable``).
    n_minors : int
        Number of maximal minors examined (stops early once g is constant).
    u_min, u_max : float
        The system's input bounds, for :attr:`in_bounds`.
    """

    values: tuple[float, ...]
    exact: tuple[sp.Expr, ...]
    never_observable: bool
    generic_rank: int
    gcd: sp.Expr
    n_minors: int
    u_min: float
    u_max: float

    @property
    def in_bounds(self) -> tuple[float, ...]:
        """The singular inputs inside the admissible interval [u_min, u_max]."""
        return tuple(v for v in self.values if self.u_min <= v <= self.u_max)

    def contains(self, u: float, tol: float = 1e-12) -> bool:
        """Is the pair singular at u (within ``tol`` of a root, or never observable)?"""
        if self.never_observable:
            return True
        return any(abs(v - float(u)) <= tol * max(1.0, abs(v)) for v in self.values)

    def to_dict(self) -> dict[str, Any]:
        return {
            "values": list(self.values),
            "exact": [str(e) for e in self.exact],
            "in_bounds": list(self.in_bounds),
            "never_observable": self.never_observable,
            "generic_rank": self.generic_rank,
            "gcd_of_maximal_minors": str(self.gcd),
        }


def singular_inputs(system: StateAffineSystem) -> SingularInputs:
    """The exact singular input set {u ∈ ℝ : rank obsv(A + uB, C) < n} of (5).

    Computes the gcd of the maximal minors of the symbolic observability matrix (module
    docstring) and its real roots (``sympy.real_roots``: exact, with multiplicity removed).
    """
    O = symbolic_observability_matrix(system)
    n = system.n
    g = sp.Poly(0, U)
    count = 0
    for rows in itertools.combinations(range(O.shape[0]), n):
        minor = sp.Poly(sp.expand(O.extract(list(rows), list(range(n))).det(method="berkowitz")), U)
        count += 1
        if minor.is_zero:
            continue
        g = minor if g.is_zero else sp.gcd(g, minor)
        if g.degree() == 0:
            break
    if g.is_zero:
        generic_rank = int(O.rank(simplify=True))
        return SingularInputs(
            values=(), exact=(), never_observable=True, generic_rank=generic_rank, gcd=sp.S.Zero,
            n_minors=count, u_min=system.u_min, u_max=system.u_max,
        )
    roots = [] if g.degree() == 0 else sorted(set(sp.real_roots(g)), key=lambda e: float(e))
    return SingularInputs(
        values=tuple(float(sp.N(e, 30)) for e in roots),
        exact=tuple(roots),
        never_observable=False,
        generic_rank=n,
        gcd=g.monic().as_expr() if g.degree() > 0 else sp.S.One,
        n_minors=count,
        u_min=system.u_min,
        u_max=system.u_max,
    )
