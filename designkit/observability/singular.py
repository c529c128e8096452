"""The singular input set of (5): the real u at which the frozen pair (C, A + uB) loses rank.

With the symbolic observability matrix O(u) = [C; C(A + uB); …; C(A + uB)^{n−1}] (entries
polynomials in u with rational coefficients), the pair is unobservable at u exactly when every
maximal (n × n) minor of O(u) vanishes at u.  Hence

* if every maximal minor is the zero polynomial, the pair is unobservable for every u
  (``never_observable``);
* otherwise the singular set is the set of real roots of g(u) = gcd of the maximal minors
  (a finite set, possibly empty).

For the drone, O(u) = [[1, 0, 0], [0, 2, 0], [0, 0, 2u]], det O(u) = 4u and the set is {0}.

When there are many maximal minors (C(pn, n) > ``max_minors``) the same set is obtained from
one determinant: by Cauchy–Binet, det(O(u)'O(u)) = Σ_I m_I(u)², which for real u vanishes iff
every minor m_I(u) does, so the singular set is the set of real roots of det(O'O).

The float entries of A, B, C are read as the rationals of their shortest decimal form
(0.1 → 1/10, 1/3 as a float → 3333333333333333/10000000000000000), so the arithmetic is exact.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from sympy.polys.matrices import DomainMatrix

from designkit.limits import check_limit
from designkit.systems import StateAffineSystem

__all__ = ["SingularInputs", "singular_inputs", "symbolic_observability_matrix"]

U = sp.Symbol("u", real=True)


def _rational(v: float) -> sp.Rational:
    """The rational whose shortest decimal form is ``repr(v)`` (0.1 → 1/10, 2.0 → 2)."""
    return sp.Integer(int(v)) if float(v).is_integer() else sp.Rational(repr(float(v)))


def _rational_matrix(M: np.ndarray) -> sp.Matrix:
    return sp.Matrix(M.shape[0], M.shape[1], [_rational(v) for v in M.ravel()])


def symbolic_observability_matrix(system: StateAffineSystem, u: sp.Symbol = U) -> sp.Matrix:
    """O(u) = [C; C(A + uB); …; C(A + uB)^{n−1}] with exact rational entries, polynomial in u.

    Parameters
    ----------
    system : StateAffineSystem
        The system (5); each float entry becomes the rational of its shortest decimal form.
    u : sympy.Symbol, optional
        The input symbol (default the real symbol ``u``).

    Returns
    -------
    sympy.Matrix
        The (pn, n) observability matrix (for the drone [[1, 0, 0], [0, 2, 0], [0, 0, 2u]]).

    Raises
    ------
    ValueError
        If ``system`` is not a StateAffineSystem.
    """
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
        g(u), the gcd of the maximal minors (0 when ``never_observable``); with
        ``method == "gram"`` the square-free part of det(O'O) instead, which has the same real
        roots.
    n_minors : int
        Number of maximal minors examined (stops early once g is constant).
    method : "minors" or "gram"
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
    method: str = "minors"

    @property
    def in_bounds(self) -> tuple[float, ...]:
        """The singular inputs inside the admissible interval [u_min, u_max]."""
        return tuple(v for v in self.values if self.u_min <= v <= self.u_max)

    def contains(self, u: float, tol: float = 1e-12) -> bool:
        """Is the pair singular at u (within ``tol`` of a root, or never observable)?

        Parameters
        ----------
        u : float
            The input value.
        tol : float, optional
            Relative distance to a root, tol · max(1, |root|), that counts as equal.

        Returns
        -------
        bool
            True at a singular input (always, when the pair is never observable).
        """
        if self.never_observable:
            return True
        return any(abs(v - float(u)) <= tol * max(1.0, abs(v)) for v in self.values)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (exact roots and the gcd as strings)."""
        return {
            "values": list(self.values),
            "exact": [str(e) for e in self.exact],
            "in_bounds": list(self.in_bounds),
            "never_observable": self.never_observable,
            "generic_rank": self.generic_rank,
            "gcd_of_maximal_minors": str(self.gcd),
            "method": self.method,
        }


def _poly_det(M: sp.Matrix) -> sp.Poly:
    """det M for a matrix polynomial in u with rational coefficients, in the domain ℚ[u]."""
    ring = sp.QQ[U]
    return sp.Poly(ring.to_sympy(DomainMatrix.from_Matrix(M).convert_to(ring).det()), U)


def _minors_gcd(O: sp.Matrix, n: int) -> tuple[sp.Poly, int]:
    g = sp.Poly(0, U)
    count = 0
    for rows in itertools.combinations(range(O.shape[0]), n):
        minor = _poly_det(O.extract(list(rows), list(range(n))))
        count += 1
        if minor.is_zero:
            continue
        g = minor if g.is_zero else sp.gcd(g, minor)
        if g.degree() == 0:
            break
    return g, count


def singular_inputs(system: StateAffineSystem, *, method: str = "auto",
                    max_minors: int = 200) -> SingularInputs:
    """The exact singular input set {u ∈ ℝ : rank obsv(A + uB, C) < n} of (5).

    ``method="minors"``: gcd of the maximal minors of the symbolic observability matrix;
    ``"gram"``: real roots of det(O'O) (Cauchy–Binet, module docstring); ``"auto"``: minors when
    there are at most ``max_minors`` of them.  Roots by ``sympy.real_roots`` (exact).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5).
    method : {"auto", "minors", "gram"}, optional
        How the polynomial whose real roots are the singular inputs is formed (above).
    max_minors : int, optional
        With ``"auto"``, the largest number of maximal minors for which ``"minors"`` is used.

    Returns
    -------
    SingularInputs
        The real singular inputs (for the drone exactly {0}), exact and as floats.

    Raises
    ------
    ValueError
        If ``method`` is not one of the three, or ``system`` is not a StateAffineSystem.
    """
    if method not in ("auto", "minors", "gram"):
        raise ValueError(f"method must be 'auto', 'minors' or 'gram'; got {method!r}")
    if not isinstance(system, StateAffineSystem):
        raise ValueError(f"system must be a StateAffineSystem; got {type(system).__name__}")
    if isinstance(max_minors, bool) or not isinstance(max_minors, int) or max_minors < 1:
        raise ValueError(f"max_minors must be a positive integer; got {max_minors!r}")
    n, p = system.n, system.p
    # the exact work is bounded before it starts: the determinant of O'O (the "gram" path, taken
    # when O(u) has more than max_minors maximal minors) grows fast with n (6 × 6 with p = 6 ran
    # for minutes), so that path is limited to n ≤ max_symbolic_dimension
    check_limit("max_dimension", n, "the state dimension n of the singular-input computation")
    n_minors = math.comb(p * n, n)
    use = method if method != "auto" else ("minors" if n_minors <= max_minors else "gram")
    if use == "gram" or n_minors > max_minors:
        check_limit("max_symbolic_dimension", n, f"n for the exact determinant of O(u)'O(u) ({p * n} × {n} "
                    f"observability matrix, {n_minors} maximal minors)")
    O = symbolic_observability_matrix(system)
    if use == "minors":
        g, count = _minors_gcd(O, n)
    else:
        gram = _poly_det(sp.expand(O.T * O))
        g = gram if gram.is_zero else sp.Poly(sp.quo(gram, sp.gcd(gram, gram.diff(U))), U)
        count = 0
    if g.is_zero:
        generic_rank = int(O.rank(simplify=True))
        return SingularInputs(
            values=(), exact=(), never_observable=True, generic_rank=generic_rank, gcd=sp.S.Zero,
            n_minors=count, u_min=system.u_min, u_max=system.u_max, method=use,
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
        method=use,
    )
