"""Exact rational arithmetic for re-verifying certificates (sympy's field ℚ = ``QQ``).

A numerical SDP returns floating-point Gram matrices.  Re-verification rounds them to rationals
and decides positive semidefiniteness *exactly*, by a symmetric Gaussian elimination (LDLᵀ)
over ℚ: a symmetric Q is PSD iff every pivot is ≥ 0 and a zero pivot has a zero row in the
current Schur complement.  Nothing here calls a solver.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from sympy import QQ

__all__ = ["to_qq", "qq_matrix", "exact_psd", "ExactPSD", "qq_to_float"]


def to_qq(x: Any, max_den: int | None = None) -> Any:
    """The rational ``x`` as an element of sympy's QQ (floats exactly, or limited denominator).

    Parameters
    ----------
    x : number
        A float, int, Fraction or anything QQ converts.
    max_den : int, optional
        Limit the denominator (``Fraction.limit_denominator``).

    Returns
    -------
    element of QQ
        The rational.
    """
    if isinstance(x, Fraction):
        f = x
    elif isinstance(x, (int, np.integer)):
        return QQ(int(x))
    elif isinstance(x, (float, np.floating)):
        f = Fraction(float(x))
    else:
        try:
            q = QQ.convert(x)
        except Exception:  # noqa: BLE001 - fall back to the float route
            f = Fraction(float(x))
        else:
            if max_den is None:
                return q
            f = Fraction(int(q.numerator), int(q.denominator))
    if max_den is not None:
        f = f.limit_denominator(max_den)
    return QQ(f.numerator, f.denominator)


def qq_to_float(x: Any) -> float:
    """Nearest float of a QQ element.

    Parameters
    ----------
    x : element of QQ
        The rational.

    Returns
    -------
    float
        Its nearest float.
    """
    return float(QQ.to_sympy(x))


def qq_matrix(a: Any, max_den: int | None = None, symmetrize: bool = False) -> list[list[Any]]:
    """A nested list of QQ elements from a 2-D array; optionally the exact symmetric part.

    Parameters
    ----------
    a : 2-D array_like
        The matrix.
    max_den : int, optional
        Limit the denominators.
    symmetrize : bool, optional
        Return the exact symmetric part ½(Q + Q').

    Returns
    -------
    list of lists
        The QQ entries.
    """
    arr = np.asarray(a, dtype=float)
    m = [[to_qq(v, max_den) for v in row] for row in arr]
    if symmetrize:
        n = len(m)
        half = QQ(1, 2)
        for i in range(n):
            for j in range(i + 1, n):
                s = (m[i][j] + m[j][i]) * half
                m[i][j] = s
                m[j][i] = s
    return m


@dataclass(frozen=True)
class ExactPSD:
    """Outcome of an exact PSD test: ``psd``, the smallest positive pivot, the rank and why not.

    Attributes
    ----------
    psd : bool
        Whether Q ⪰ 0.
    min_pivot : float
        The smallest positive pivot of the elimination.
    rank : int
        The rank of Q.
    reason : str
        Why Q is not PSD (empty when it is).
    """

    psd: bool
    min_pivot: float
    rank: int
    reason: str = ""


def _lcm(a: int, b: int) -> int:
    import math as _m

    return a // _m.gcd(a, b) * b


def exact_pd_bareiss(q: Sequence[Sequence[Any]]) -> ExactPSD | None:
    """Exact positive-definiteness by Sylvester's criterion with fraction-free (Bareiss) elimination.

    Q is scaled by the common denominator to an integer matrix Z; Bareiss's integer recursion
    z_ij ← (z_kk z_ij − z_ik z_kj) / z_{k−1,k−1} (exact division) yields the leading principal
    minors Δ_k as its pivots; Q ≻ 0 ⇔ Δ_k > 0 for all k.  Returns None when some Δ_k ≤ 0 (the
    caller then decides semidefiniteness by :func:`exact_psd`'s rational LDLᵀ).

    Parameters
    ----------
    q : square nested sequence
        The symmetric rational matrix.

    Returns
    -------
    ExactPSD or None
        The outcome when Q is positive definite, None when it is not (then use :func:`exact_psd`).
    """
    n = len(q)
    den = 1
    for row in q:
        for v in row:
            den = _lcm(den, int(v.denominator))
    z = [[int(v.numerator) * (den // int(v.denominator)) for v in row] for row in q]
    prev = 1
    minors = []
    for k in range(n):
        piv = z[k][k]
        if piv <= 0:
            return None
        minors.append(piv)
        zk = z[k]
        for i in range(k + 1, n):
            zi = z[i]
            zik = zi[k]
            for j in range(i, n):
                zi[j] = (piv * zi[j] - zik * zk[j]) // prev
            for j in range(i + 1, n):
                z[j][i] = zi[j]
        prev = piv
    pivots = [minors[0] / den] + [minors[k] / minors[k - 1] / den for k in range(1, n)] if n else []
    return ExactPSD(True, float(min(pivots)) if pivots else 0.0, n)


def exact_psd(q: Sequence[Sequence[Any]]) -> ExactPSD:
    """Decide Q ⪰ 0 exactly over ℚ by symmetric elimination (LDLᵀ with zero-pivot handling).

    ``q`` must be square with QQ entries and exactly symmetric.  Positive definite matrices are
    decided fast by :func:`exact_pd_bareiss` (integer arithmetic); otherwise rational LDLᵀ.
    Returns the smallest positive pivot (a float, for the margin); ``psd=False`` with the reason
    otherwise.

    Parameters
    ----------
    q : square nested sequence
        The symmetric rational matrix.

    Returns
    -------
    ExactPSD
        ``psd``, the smallest positive pivot, the rank and, if not PSD, why.
    """
    n = len(q)
    for i in range(n):
        if len(q[i]) != n:
            return ExactPSD(False, float("nan"), 0, "matrix is not square")
        for j in range(i + 1, n):
            if q[i][j] != q[j][i]:
                return ExactPSD(False, float("nan"), 0, f"not symmetric at ({i}, {j})")
    fast = exact_pd_bareiss(q)
    if fast is not None:
        return fast
    a = [list(row) for row in q]
    for i in range(n):
        if len(a[i]) != n:
            return ExactPSD(False, float("nan"), 0, "matrix is not square")
        for j in range(i + 1, n):
            if a[i][j] != a[j][i]:
                return ExactPSD(False, float("nan"), 0, f"not symmetric at ({i}, {j})")
    zero = QQ(0)
    min_piv = float("inf")
    rank = 0
    for k in range(n):
        piv = a[k][k]
        if piv < zero:
            return ExactPSD(False, qq_to_float(piv), rank, f"negative pivot {qq_to_float(piv):.3e} at {k}")
        if piv == zero:
            for j in range(k + 1, n):
                if a[k][j] != zero:
                    return ExactPSD(False, 0.0, rank, f"zero pivot at {k} with a non-zero row")
            continue
        rank += 1
        min_piv = min(min_piv, qq_to_float(piv))
        row = a[k]
        for i in range(k + 1, n):
            if row[i] == zero:
                continue
            f = row[i] / piv
            ai = a[i]
            for j in range(i, n):
                if row[j] != zero:
                    ai[j] -= f * row[j]
            for j in range(i + 1, n):
                a[j][i] = ai[j]
    return ExactPSD(True, min_piv if rank else 0.0, rank)


# =============================================================================================
# Exact polynomials in two (or more) variables: dict exponent-tuple -> QQ
# =============================================================================================

Mono = tuple[int, ...]
QPoly = dict[Mono, Any]


def qpoly_add(*ps: QPoly) -> QPoly:
    """Exact sum of polynomials (zero coefficients dropped).

    Parameters
    ----------
    *ps : QPoly
        The polynomials.

    Returns
    -------
    QPoly
        Their sum.
    """
    out: QPoly = {}
    for p in ps:
        for m, c in p.items():
            out[m] = out.get(m, QQ(0)) + c
    return {m: c for m, c in out.items() if c != 0}


def qpoly_scale(p: QPoly, s: Any) -> QPoly:
    """s · p, exactly.

    Parameters
    ----------
    p : QPoly
        The polynomial.
    s : element of QQ
        The factor.

    Returns
    -------
    QPoly
        s · p.
    """
    return {m: c * s for m, c in p.items() if c * s != 0}


def qpoly_mul(p: QPoly, q: QPoly) -> QPoly:
    """p · q, exactly.

    Parameters
    ----------
    p : QPoly
        First factor.
    q : QPoly
        Second factor.

    Returns
    -------
    QPoly
        p · q.
    """
    out: QPoly = {}
    for m1, c1 in p.items():
        for m2, c2 in q.items():
            m = tuple(a + b for a, b in zip(m1, m2, strict=True))
            out[m] = out.get(m, QQ(0)) + c1 * c2
    return {m: c for m, c in out.items() if c != 0}


def qpoly_diff(p: QPoly, var: int) -> QPoly:
    """∂p/∂x_var, exactly.

    Parameters
    ----------
    p : QPoly
        The polynomial.
    var : int
        Index of the variable.

    Returns
    -------
    QPoly
        ∂p/∂x_var.
    """
    out: QPoly = {}
    for m, c in p.items():
        if m[var] > 0:
            mm = list(m)
            mm[var] -= 1
            out[tuple(mm)] = c * m[var]
    return out


def qpoly_gram(basis: Sequence[Mono], Q: Sequence[Sequence[Any]]) -> QPoly:
    """m(x)' Q m(x) for the monomial vector ``basis``, exactly.

    Parameters
    ----------
    basis : sequence of monomials
        The monomial vector m(x).
    Q : square nested sequence
        The rational Gram matrix.

    Returns
    -------
    QPoly
        m(x)' Q m(x).
    """
    out: QPoly = {}
    n = len(basis)
    for a in range(n):
        for b in range(n):
            c = Q[a][b]
            if c != 0:
                m = tuple(i + j for i, j in zip(basis[a], basis[b], strict=True))
                out[m] = out.get(m, QQ(0)) + c
    return {m: c for m, c in out.items() if c != 0}


def qpoly_from_sympy(expr: Any, gens: Sequence[Any]) -> QPoly:
    """Exact QPoly of a sympy polynomial expression with rational coefficients.

    Parameters
    ----------
    expr : sympy expression
        A polynomial with rational coefficients.
    gens : sequence of symbols
        The variables, in order.

    Returns
    -------
    QPoly
        Its exact coefficients.
    """
    import sympy as sp

    P = sp.Poly(sp.expand(expr), *gens, domain="QQ")
    return {tuple(int(e) for e in m): QQ.convert(c) for m, c in P.terms() if c != 0}


def qpoly_to_sympy(p: QPoly, gens: Sequence[Any]) -> Any:
    """The sympy expression of a QPoly.

    Parameters
    ----------
    p : QPoly
        The polynomial.
    gens : sequence of sympy expressions
        What to substitute for the variables.

    Returns
    -------
    sympy expression
        The polynomial.
    """
    import sympy as sp

    return sp.Add(*[QQ.to_sympy(c) * sp.Mul(*[g**e for g, e in zip(gens, m, strict=True)])
                    for m, c in sorted(p.items())])


def qpoly_abs_bound(p: QPoly, radius: float) -> float:
    """Σ |c_α| radius^{|α|} ≥ sup over the box |xᵢ| ≤ radius of |p| (a rigorous float bound).

    Parameters
    ----------
    p : QPoly
        The polynomial.
    radius : float
        Half-width of the box.

    Returns
    -------
    float
        The bound.
    """
    return float(sum(abs(qq_to_float(c)) * radius ** sum(m) for m, c in p.items())) * (1 + 1e-12)


def project_gram(basis: Sequence[Mono], Q: Sequence[Sequence[Any]], target: QPoly
                 ) -> tuple[list[list[Any]] | None, str]:
    """Exact orthogonal projection of Q onto {Q' symmetric : m'Q'm = target} (Peyrl–Parrilo).

    Every entry (a, b) with m_a + m_b = α moves by (target_α − Σ_{m_c+m_d=α} Q_cd) / #α, which
    keeps Q symmetric and makes the identity exact.  Fails (None) when ``target`` has a monomial
    that no product m_a m_b produces.

    Parameters
    ----------
    basis : sequence of monomials
        The monomial vector m.
    Q : square nested sequence
        The rational Gram matrix to project.
    target : QPoly
        The polynomial m'Q'm must equal.

    Returns
    -------
    (list of lists or None, str)
        The projected Gram matrix (None if the target has a monomial outside m m') and the reason.
    """
    n = len(basis)
    groups: dict[Mono, list[tuple[int, int]]] = {}
    for a in range(n):
        for b in range(n):
            m = tuple(i + j for i, j in zip(basis[a], basis[b], strict=True))
            groups.setdefault(m, []).append((a, b))
    missing = [m for m, c in target.items() if c != 0 and m not in groups]
    if missing:
        return None, f"monomials {missing[:4]} of the slack are outside the Gram basis products"
    out = [list(row) for row in Q]
    for m, pairs in groups.items():
        s = sum((out[a][b] for a, b in pairs), QQ(0))
        corr = (target.get(m, QQ(0)) - s) / len(pairs)
        if corr != 0:
            for a, b in pairs:
                out[a][b] += corr
    return out, ""


# =============================================================================================
# Float SOS programs on cvxpy: affine polynomial expressions over Gram/scalar blocks
# =============================================================================================


def monomials(nvars: int, dmin: int, dmax: int) -> list[Mono]:
    """All exponent tuples with dmin ≤ |α| ≤ dmax, graded lexicographic.

    Parameters
    ----------
    nvars : int
        Number of variables.
    dmin : int
        Smallest total degree.
    dmax : int
        Largest total degree.

    Returns
    -------
    list of tuples
        The exponent tuples.
    """
    import itertools

    out: list[Mono] = []
    for d in range(max(dmin, 0), dmax + 1):
        for c in itertools.product(range(d + 1), repeat=nvars):
            if sum(c) == d:
                out.append(tuple(c))
    return sorted(set(out), key=lambda m: (sum(m), tuple(-e for e in m)))


@dataclass
class SolveRecord:
    """One SDP solve: solver, status, time, residuals, and whether a fallback was used."""

    solver: str
    status: str
    solve_time_s: float
    setup_time_s: float
    objective: float | None
    eq_residual: float | None
    min_gram_eig: float | None
    fallback: bool
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record of the solve (solver, status, times, objective, residuals).
        """
        return {"solver": self.solver, "status": self.status, "solve_time_s": self.solve_time_s,
                "setup_time_s": self.setup_time_s, "objective": self.objective,
                "eq_residual": self.eq_residual, "min_gram_eig": self.min_gram_eig,
                "fallback": self.fallback, "message": self.message}


class AffPoly:
    """A polynomial whose coefficients are affine in the program's blocks (and parameters).

    ``terms[block]`` is a list of (parameter or None, sparse matrix n_mon × block size): the
    coefficient vector is Σ param · S @ vec(block) + const.
    """

    def __init__(self, space: MonomialSpace, terms: dict[str, list[tuple[Any, Any]]] | None = None,
                 const: np.ndarray | None = None) -> None:
        self.space = space
        self.terms = terms or {}
        self.const = np.zeros(space.size) if const is None else const

    def __add__(self, other: AffPoly) -> AffPoly:
        terms = {k: list(v) for k, v in self.terms.items()}
        for k, v in other.terms.items():
            terms.setdefault(k, []).extend(v)
        return AffPoly(self.space, terms, self.const + other.const)

    def __neg__(self) -> AffPoly:
        return self.scale(-1.0)

    def __sub__(self, other: AffPoly) -> AffPoly:
        return self + (-other)

    def scale(self, s: float, param: Any = None) -> AffPoly:
        """s · self, or param · s · self for a cvxpy parameter (the constant must then be 0).

        Parameters
        ----------
        s : float
            The factor.
        param : cvxpy.Parameter, optional
            A parameter multiplying the polynomial.

        Returns
        -------
        AffPoly
            The scaled polynomial.
        """
        terms = {}
        for k, v in self.terms.items():
            new = []
            for p, S in v:
                if param is not None and p is not None:
                    raise ValueError("products of two parameters are not affine")
                new.append((param if param is not None else p, S * s))
            terms[k] = new
        if param is not None and np.any(self.const):
            raise ValueError("param × constant polynomial: put the constant in a scalar block")
        return AffPoly(self.space, terms, self.const * s if param is None else self.const * 0)

    def mul(self, poly: dict[Mono, float]) -> AffPoly:
        """self · poly for a fixed float polynomial.

        Parameters
        ----------
        poly : dict of monomial to float
            The factor.

        Returns
        -------
        AffPoly
            The product.
        """
        L = self.space.mul_matrix(poly)
        return AffPoly(self.space, {k: [(p, L @ S) for p, S in v] for k, v in self.terms.items()},
                       L @ self.const)

    def diff(self, var: int) -> AffPoly:
        """∂(self)/∂x_var, as an affine polynomial in the same unknowns.

        Parameters
        ----------
        var : int
            Index of the variable.

        Returns
        -------
        AffPoly
            The derivative.
        """
        D = self.space.diff_matrix(var)
        return AffPoly(self.space, {k: [(p, D @ S) for p, S in v] for k, v in self.terms.items()},
                       D @ self.const)


class MonomialSpace:
    """Coefficient vectors over all monomials of degree ≤ ``dmax`` in ``nvars`` variables."""

    def __init__(self, nvars: int, dmax: int) -> None:
        self.nvars = nvars
        self.dmax = dmax
        self.monos = monomials(nvars, 0, dmax)
        self.index = {m: i for i, m in enumerate(self.monos)}
        self.size = len(self.monos)
        self._diff: dict[int, Any] = {}

    def vec(self, poly: dict[Mono, float]) -> np.ndarray:
        """Coefficient vector of a fixed float polynomial in this space's monomial order.

        Parameters
        ----------
        poly : dict of monomial to float
            The polynomial.

        Returns
        -------
        ndarray
            Its coefficients.
        """
        v = np.zeros(self.size)
        for m, c in poly.items():
            if m not in self.index:
                raise ValueError(f"monomial {m} exceeds the degree bound {self.dmax}")
            v[self.index[m]] += float(c)
        return v

    def mul_matrix(self, poly: dict[Mono, float]) -> Any:
        """Sparse matrix of the multiplication by a fixed polynomial, coefficients to coefficients.

        Parameters
        ----------
        poly : dict of monomial to float
            The factor.

        Returns
        -------
        scipy.sparse matrix
            L with coeffs(p · poly) = L coeffs(p).
        """
        import scipy.sparse as sps

        rows, cols, vals = [], [], []
        for j, m in enumerate(self.monos):
            for mp, c in poly.items():
                if float(c) == 0.0:
                    continue
                mm = tuple(a + b for a, b in zip(m, mp, strict=True))
                if mm in self.index:
                    rows.append(self.index[mm])
                    cols.append(j)
                    vals.append(float(c))
        return sps.csr_matrix((vals, (rows, cols)), shape=(self.size, self.size))

    def diff_matrix(self, var: int) -> Any:
        """Sparse matrix of ∂/∂x_var, coefficients to coefficients.

        Parameters
        ----------
        var : int
            Index of the variable.

        Returns
        -------
        scipy.sparse matrix
            D with coeffs(∂p/∂x_var) = D coeffs(p).
        """
        import scipy.sparse as sps

        if var not in self._diff:
            rows, cols, vals = [], [], []
            for j, m in enumerate(self.monos):
                if m[var] > 0:
                    mm = list(m)
                    mm[var] -= 1
                    rows.append(self.index[tuple(mm)])
                    cols.append(j)
                    vals.append(float(m[var]))
            self._diff[var] = sps.csr_matrix((vals, (rows, cols)), shape=(self.size, self.size))
        return self._diff[var]

    def gram_matrix(self, basis: Sequence[Mono]) -> Any:
        """Sparse map vec_F(Q) ↦ coefficients of m'Qm (column-major vec, as cvxpy's vec).

        Parameters
        ----------
        basis : sequence of monomials
            The monomial vector m.

        Returns
        -------
        scipy.sparse matrix
            The map.
        """
        import scipy.sparse as sps

        n = len(basis)
        rows, cols = [], []
        for a in range(n):
            for b in range(n):
                m = tuple(i + j for i, j in zip(basis[a], basis[b], strict=True))
                rows.append(self.index[m])
                cols.append(a + b * n)
        return sps.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(self.size, n * n))


class SOSProgram:
    """A small SOS program on cvxpy: Gram blocks (PSD), free scalars, polynomial identities.

    Each identity ``expr == 0`` is imposed coefficient by coefficient.  :meth:`solve` runs
    Clarabel and falls back to SCS when Clarabel raises, fails or reports an inaccurate
    solution; every attempt is recorded with status, time and residuals.
    """

    def __init__(self, nvars: int, dmax: int) -> None:
        self.space = MonomialSpace(nvars, dmax)
        self.blocks: dict[str, Any] = {}
        self.bases: dict[str, list[Mono]] = {}
        self.constraints: list[Any] = []
        self.identities: list[tuple[str, AffPoly]] = []
        self._problem: Any = None
        self._eq: list[tuple[str, Any]] = []

    def gram(self, name: str, basis: Sequence[Mono]) -> AffPoly:
        """A new SOS polynomial m'Qm, Q ⪰ 0, on the monomial ``basis``.

        Parameters
        ----------
        name : str
            Name of the Gram block.
        basis : list of monomials
            The monomial vector m.

        Returns
        -------
        AffPoly
            m'Qm with a new PSD variable Q.
        """
        import cvxpy as cp

        n = len(basis)
        Q = cp.Variable((n, n), symmetric=True, name=name)
        self.blocks[name] = Q
        self.bases[name] = list(basis)
        self.constraints.append(Q >> 0)
        return AffPoly(self.space, {name: [(None, self.space.gram_matrix(basis))]})

    def scalar(self, name: str, poly: dict[Mono, float] | None = None) -> AffPoly:
        """A new free scalar s, as the polynomial s · poly (poly defaults to 1).

        Parameters
        ----------
        name : str
            Name of the scalar.
        poly : dict, optional
            The float polynomial it multiplies (default 1).

        Returns
        -------
        AffPoly
            s · poly.
        """
        import cvxpy as cp
        import scipy.sparse as sps

        s = cp.Variable(name=name)
        self.blocks[name] = s
        v = self.space.vec(poly if poly is not None else {(0,) * self.space.nvars: 1.0})
        return AffPoly(self.space, {name: [(None, sps.csr_matrix(v.reshape(-1, 1)))]})

    def const(self, poly: dict[Mono, float]) -> AffPoly:
        """A fixed float polynomial as an affine polynomial of the program.

        Parameters
        ----------
        poly : dict of monomial to float
            The polynomial.

        Returns
        -------
        AffPoly
            It, with no unknowns.
        """
        return AffPoly(self.space, {}, self.space.vec(poly))

    def _vec(self, name: str) -> Any:
        import cvxpy as cp

        b = self.blocks[name]
        return cp.vec(b, order="F") if b.ndim == 2 else cp.reshape(b, (1,), order="F")

    def identity(self, name: str, expr: AffPoly) -> None:
        """Impose expr ≡ 0 (all coefficients).

        Parameters
        ----------
        name : str
            Name of the identity.
        expr : AffPoly
            The affine polynomial that must vanish.

        Returns
        -------
        None
            The equality constraints are recorded.
        """
        import scipy.sparse as sps

        rows = set(np.nonzero(expr.const)[0].tolist())
        for v in expr.terms.values():
            for _, S in v:
                rows |= set(sps.csr_matrix(S).nonzero()[0].tolist())
        idx = np.array(sorted(rows), dtype=int)
        if idx.size == 0:
            return
        total = expr.const[idx]
        lhs = 0
        for k, v in expr.terms.items():
            vec = self._vec(k)
            for p, S in v:
                term = sps.csr_matrix(S)[idx] @ vec
                lhs = lhs + (p * term if p is not None else term)
        self.identities.append((name, expr))
        self._eq.append((name, lhs + total == 0))

    def value(self, name: str) -> np.ndarray | float | None:
        """The solved value of a block (None before a solve).

        Parameters
        ----------
        name : str
            The block's name.

        Returns
        -------
        ndarray, float or None
            Its value.
        """
        v = self.blocks[name].value
        if v is None:
            return None
        return np.array(v) if np.ndim(v) else float(v)

    def build(self, objective: Any) -> None:
        """Assemble the cvxpy problem with ``objective`` and every recorded constraint.

        Parameters
        ----------
        objective : cvxpy objective
            ``cp.Maximize(...)`` or ``cp.Minimize(...)``.
        """
        import cvxpy as cp

        self._problem = cp.Problem(objective, self.constraints + [c for _, c in self._eq])

    def solve(self, solvers: Sequence[str] = ("CLARABEL", "SCS")) -> SolveRecord:
        """Solve; fall back along ``solvers``; never raise.  Residuals measured from the values.

        Parameters
        ----------
        solvers : tuple of str, optional
            The cvxpy solvers tried in turn.

        Returns
        -------
        SolveRecord
            Status, objective, time, residuals and which solver answered.
        """
        import time as _time
        import warnings

        last = SolveRecord("none", "solver_error", 0.0, 0.0, None, None, None, False, "not solved")
        first_inaccurate: str | None = None
        for k, solver in enumerate(solvers):
            t0 = _time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    kw = {"max_iters": 20000, "eps": 1e-9} if solver == "SCS" else {}
                    self._problem.solve(solver=solver, **kw)
                status = str(self._problem.status)
                msg = ""
            except Exception as exc:  # noqa: BLE001 - recorded; the fallback runs
                status, msg = "solver_error", f"{type(exc).__name__}: {exc}"
            dt = _time.perf_counter() - t0
            st = self._problem.solver_stats
            setup = float(getattr(st, "setup_time", 0.0) or 0.0) if st is not None else 0.0
            res, mineig = self._residuals() if status in ("optimal", "optimal_inaccurate") else (None, None)
            obj = self._problem.value if status in ("optimal", "optimal_inaccurate") else None
            last = SolveRecord(solver, status, dt, setup, None if obj is None else float(obj), res, mineig,
                               fallback=k > 0, message=msg)
            if status == "optimal":
                return last
            if status == "optimal_inaccurate" and first_inaccurate is None:
                first_inaccurate = solver
        if first_inaccurate is not None and first_inaccurate != last.solver:
            # the fallback did no better: restore the earlier inaccurate point (deterministic re-solve)
            keep = self.solve((first_inaccurate,))
            keep.message = (f"fallback {last.solver} ended {last.status}; kept {first_inaccurate}'s "
                            "inaccurate solution")
            keep.fallback = True
            return keep
        return last

    def _residuals(self) -> tuple[float | None, float | None]:
        try:
            res = 0.0
            for _, c in self._eq:
                r = c.residual
                res = max(res, float(np.max(np.abs(r))) if np.size(r) else 0.0)
            mins = [float(np.min(np.linalg.eigvalsh(self.blocks[n].value))) for n in self.bases
                    if self.blocks[n].value is not None]
            return res, (min(mins) if mins else None)
        except Exception:  # noqa: BLE001
            return None, None
