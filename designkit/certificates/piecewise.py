"""The feedback system (9) of a piecewise-rational law as exact polynomial pieces (for SOS).

Coordinates centred at the target: x̄ = x̃ − x̃*, ȳ = ỹ − ỹ* (drone: x̄ = x̃, ȳ = ỹ + r).  A law whose
sympy view is Piecewise((N₁/D₁, region₁), (N₂/D₂, region₂), …) with polynomial N, D and polynomial
region inequalities g ≥ 0 gives on region j the polynomial field

    D_j f_j = D_j (A_FF x + b_F) + N_j B_FF x      (for the drone x̄' = u ỹ + 1, ȳ' = −u x̃),

stored with exact rational coefficients (:data:`designkit.certificates.sos.QPoly`), which is what
the SOS certificates of :mod:`designkit.certificates.sos_annulus` are written and re-verified in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import sympy as sp

from designkit.certificates.sos import QPoly, qpoly_from_sympy
from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem

__all__ = ["PiecewisePolyField", "Region", "piecewise_field", "has_piecewise_rational_view", "XB", "YB"]

XB, YB = sp.symbols("xbar ybar", real=True)


@dataclass(frozen=True)
class Region:
    """One piece: the closure {g_l ≥ 0 ∀l} and the polynomial field D·f there (exact QPoly).

    Attributes
    ----------
    ineqs : tuple of QPoly
        The region {g_l ≥ 0}.
    Df : (QPoly, QPoly)
        D·f on the region.
    D : QPoly
        The denominator D (> 0 on the region).
    description : str
        Human-readable region and branch.
    """

    ineqs: tuple[QPoly, ...]
    Df: tuple[QPoly, QPoly]
    D: QPoly
    description: str

    @property
    def degree(self) -> int:
        return max(sum(m) for p in (*self.Df, self.D) for m in p) if any(self.Df) else 0


@dataclass(frozen=True)
class PiecewisePolyField:
    """The feedback system (9) of a piecewise-rational law in centred coordinates (x̄, ȳ).

    Attributes
    ----------
    regions : tuple of Region
        The pieces.
    center : (float, float)
        The target (x̃*, ỹ*).
    law_name : str
        Name of the law.
    scale : sympy Rational
        s: the polynomials are in q = (x̄, ȳ)/s.
    """

    regions: tuple[Region, ...]
    center: tuple[float, float]
    law_name: str
    scale: Any = 1  # s (a sympy Rational): the polynomials are in q = (x̄, ȳ)/s, q̇ = f(s q)/s


def _as_poly_or_none(expr: sp.Expr) -> sp.Expr | None:
    e = sp.expand(expr)
    return e if e.is_polynomial(XB, YB) else None


def _relational_to_ineq(rel: Any) -> sp.Expr | None:
    """g with {rel} = {g ≥ 0} (closure); None if not a polynomial inequality."""
    if isinstance(rel, (sp.GreaterThan, sp.StrictGreaterThan)):
        g = rel.lhs - rel.rhs
    elif isinstance(rel, (sp.LessThan, sp.StrictLessThan)):
        g = rel.rhs - rel.lhs
    else:
        return None
    return _as_poly_or_none(g)


def _cond_ineqs(cond: Any) -> list[sp.Expr] | None:
    if cond is sp.true:
        return []
    if isinstance(cond, sp.And):
        out = []
        for a in cond.args:
            g = _relational_to_ineq(a)
            if g is None:
                return None
            out.append(g)
        return out
    g = _relational_to_ineq(cond)
    return None if g is None else [g]


def has_piecewise_rational_view(law: FeedbackLaw) -> bool:
    """True when ``law.sympy()`` is a rational function or a Piecewise of rational branches.

    Parameters
    ----------
    law : FeedbackLaw
        The law; ``law.sympy()`` is None when it has no closed form (then False).  An exception
        raised by a broken sympy view propagates (it is not read as "no view").

    Returns
    -------
    bool
        Whether the SOS engine applies.
    """
    expr = law.sympy()
    if expr is None:
        return False
    xt, yt = sp.Symbol("xt", real=True), sp.Symbol("yt", real=True)
    branches = expr.args if isinstance(expr, sp.Piecewise) else [(expr, sp.true)]
    for e, _c in branches:
        if not sp.together(e).is_rational_function(xt, yt):
            return False
    return True


def piecewise_field(problem: Problem, law: FeedbackLaw, scale: float = 1.0) -> PiecewisePolyField:
    """Regions and polynomial fields D·f of (9) for a piecewise-rational law (ValueError if not).

    With ``scale`` s the polynomials are written in the scaled coordinates q = (x̄, ȳ)/s (so
    that the certificate's monomials are O(1) on the unit disk): D(sq), D(sq) f(sq)/s, g(sq).

    Branch i of Piecewise((e₁, c₁), …) applies on c_i ∧ ¬c₁ ∧ … ∧ ¬c_{i−1}; the closure of each
    negated single inequality is used (continuity of u makes the closed pieces consistent), a
    compound earlier condition is dropped (a larger region: still sound, more demanding).

    Parameters
    ----------
    problem : Problem
        The problem; its feedback coordinates must form the closed subsystem (9).
    law : FeedbackLaw
        A law with a piecewise-rational sympy view.
    scale : float, optional
        s: the polynomials are written in q = (x̄, ȳ)/s.

    Returns
    -------
    PiecewisePolyField
        The regions with their exact polynomials.

    Raises
    ------
    ValueError
        If the law has no sympy view, a branch is not rational or a condition not polynomial, or the
        feedback coordinates are not closed.
    """
    s = problem.system
    F = list(problem.feedback_indices)
    if len(F) != 2:
        raise ValueError("SOS certificates are for laws of two coordinates")
    x0, y0 = (float(v) for v in problem.feedback_target)
    q = lambda v: sp.nsimplify(float(v), rational=True)  # noqa: E731
    cx, cy = q(x0), q(y0)
    expr = law.sympy(XB + cx, YB + cy)
    if expr is None:
        raise ValueError(f"law {law.name!r} has no sympy view")
    branches = list(expr.args) if isinstance(expr, sp.Piecewise) else [(expr, sp.true)]
    AFF = sp.Matrix([[q(s.A[i, j]) for j in F] for i in F])
    BFF = sp.Matrix([[q(s.B[i, j]) for j in F] for i in F])
    bF = sp.Matrix([q(s.b[i]) for i in F])
    others = [j for j in range(s.n) if j not in F]
    if any(s.A[i, j] != 0 or s.B[i, j] != 0 for i in F for j in others):
        raise ValueError("the feedback coordinates do not form a closed subsystem (9)")
    X = sp.Matrix([XB + cx, YB + cy])
    S = sp.nsimplify(float(scale), rational=True)
    regions = []
    previous: list[list[sp.Expr] | None] = []
    for e, c in branches:
        own = _cond_ineqs(c)
        if own is None:
            raise ValueError(f"branch condition {c} is not a polynomial inequality")
        ineqs = list(own)
        for prev in previous:
            if prev is not None and len(prev) == 1:
                ineqs.append(-prev[0])
        previous.append(own)
        num, den = sp.fraction(sp.together(sp.expand(e)))
        num, den = _as_poly_or_none(num), _as_poly_or_none(den)
        if num is None or den is None:
            raise ValueError(f"branch {e} is not a rational function of (x̃, ỹ)")
        # orient the denominator positive at a point of the region (checked by the SOS program)
        # and normalize u = N/D (sp.together can leave coefficients of 1e34)
        if float(den.subs({XB: 0, YB: 0})) < 0:
            num, den = -num, -den
        cmax = max(abs(c) for c in sp.Poly(den, XB, YB).coeffs())
        d0 = den.subs({XB: 0, YB: 0})
        norm = d0 if d0 >= cmax / 1000 else cmax  # D(target) = 1 unless that blows up the others
        num, den = sp.expand(num / norm), sp.expand(den / norm)
        Df = den * (AFF * X + bF) + num * (BFF * X)
        sub = {XB: S * XB, YB: S * YB}
        regions.append(Region(
            ineqs=tuple(qpoly_from_sympy(g.subs(sub, simultaneous=True), (XB, YB)) for g in ineqs),
            Df=(qpoly_from_sympy(Df[0].subs(sub, simultaneous=True) / S, (XB, YB)),
                qpoly_from_sympy(Df[1].subs(sub, simultaneous=True) / S, (XB, YB))),
            D=qpoly_from_sympy(den.subs(sub, simultaneous=True), (XB, YB)),
            description=f"{' ∧ '.join(f'{g} ≥ 0' for g in ineqs) or 'everywhere'}: u = {sp.simplify(e)}",
        ))
    return PiecewisePolyField(tuple(regions), (x0, y0), law.name, S)


