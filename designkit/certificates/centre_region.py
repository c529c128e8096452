"""A region certificate for (9) in the centre case: a quartic weak-focus Lyapunov function, proved on cells.

When u* is an input bound every smooth law λ with values in [u_min, u_max] has ∇λ(z_F*) = 0, so
the linearization of (9), ż_F = f(z_F) = A z_F + λ(z_F)(B z_F + b_u) + b, at the target is the
open loop J = A + u*B; when J has eigenvalues ±iω (tr J = 0 < det J, decided exactly) the
quadratic certificate of :mod:`designkit.certificates.region` has nothing to work with.  For a
law whose closed form is rational, λ = N/D with D(z_F*) ≠ 0 (the smooth bounded family's bound
form u = u* ± ΔQ/(1 + Q) is one), :func:`certify_centre_region` proves instead:

1. **The weak focus, exactly.**  In δ = z_F − z_F* the field is f = G/D with G = D f₀ + N f₁
   polynomial (f₀ = A z_F + b, f₁ = B z_F + b_u); its Taylor terms f₁ = Jδ, f₂, f₃ come from the
   truncated geometric series of 1/D (rational arithmetic: the law's θ are taken as the exact
   rationals of their double values).  :func:`designkit.feedback.weak_focus.solve_homological`
   gives V = V₂ + V₃ + V₄, V₂ = δ'Pδ with J'P + PJ = 0, and the coefficient c₄ with
   V̇ = c₄V₂² + O(|δ|⁵).  The exact identities are checked: the coefficients of degree 0…3 of
   D·V̇ = ∇V·G vanish and its degree-4 part is D(0) c₄ V₂².  c₄ > 0 (an unstable weak focus)
   is refused (``failed``), c₄ = 0 is undecided at this order (``not applicable``).
2. **Near the target, in polar coordinates.**  With a rational T (T'PT ≈ I) and
   δ = ρ T(cos φ, sin φ), Φ(ρ, φ) = ∇V·G/ρ⁴, Ψ = V/ρ² and D are polynomials in (ρ, cos φ, sin φ);
   on the polar boxes of [0, R] × [0, 2π) (φ = 2πt, t on a dyadic grid) Φ < 0, Ψ > 0 and D > 0
   are proved by outward-rounded interval arithmetic, refining where a box fails; ρ₀ is the
   radius up to which every box passed, so V̇ < 0 < V on the disk E = {0 < |T⁻¹δ| ≤ ρ₀}.
3. **Away from it, on Cartesian cells.**  A dyadic grid of the square S = [−H, H]² in δ,
   refined best-first: a cell is *outside* (inf V > c), *in the disk* (sup |T⁻¹δ|² ≤ ρ₀²) or
   *passed* (sup ∇V·G < 0 by the centered form about the cell centre, inf D > 0, inf V > 0).
   The level c is just below the smallest inf V over the cells that failed at the finest level
   and over the cells touching ∂S, so V > c on ∂S.  Then K = {δ ∈ S : V(δ) ≤ c} is compact,
   forward invariant (a solution can leave K only through ∂S, where V > c, while V does not
   increase in K) and V̇ < 0 < V on K \\ {0}: every solution in K converges to z_F*
   (Lyapunov).  K is the certified region, "sublevel set of a quartic weak-focus Lyapunov
   function" within S.

``CentreRegionCertificate.verify()`` recomputes from the problem, the law and the public fields
(V, c, ρ₀, T, the grids and the boxes), reading no verdict back: f₂, f₃, J and c₄ from the law's
closed form; V's homological identities (exact, sympy); the tilings (integer indices); on
*every* polar box that meets the disk, Φ < 0, Ψ > 0, D > 0 again with ``mpmath.iv`` (an
independent interval implementation, cos and sin enclosed by it); on *every* Cartesian cell its
stated test again with the numpy intervals of :mod:`designkit.certificates.intervals`, and inf V > c
on the cells touching ∂S.  A file's V is parsed by :func:`parse_polynomial` (an AST whitelist of
integer literals, ``d1``, ``d2``, +, −, ×, /, integer powers), never evaluated as code.
"""

from __future__ import annotations

import ast
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.base import Verdict
from designkit.certificates.cells import _check_tiling, _leaf_boxes
from designkit.certificates.intervals import Interval, compile_interval, compile_mpmath_iv
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.linearization import closed_loop_jacobian, local_stability
from designkit.feedback.subsystem import feedback_subsystem
from designkit.feedback.weak_focus import homogeneous_part, lie_derivative, solve_homological, truncate
from designkit.limits import LIMITS
from designkit.systems import Problem

__all__ = [
    "CentreRegionCertificate",
    "certify_centre_region",
    "centre_focus_data",
    "parse_polynomial",
    "centre_certificate_from_dict",
    "REGION_KIND",
]

REGION_KIND = "sublevel set of a quartic weak-focus Lyapunov function"
D1, D2 = sp.symbols("d1 d2", real=True)
_RHO, _C, _S = sp.symbols("rho c s", real=True)
_XT, _YT = sp.symbols("xt yt", real=True)
CELL_NONE, CELL_PASSED, CELL_OUTSIDE, CELL_DISK = 0, 1, 3, 4
POLAR_NONE, POLAR_PASSED = 0, 1


class _NotApplicable(Exception):
    """The mathematics of this certificate does not apply (the message says why)."""


def _rat(M: np.ndarray) -> sp.Matrix:
    return sp.Matrix([[sp.Rational(float(v)) for v in row] for row in np.atleast_2d(M)])


def centre_focus_data(problem: Problem, law: FeedbackLaw) -> dict[str, Any]:
    """The exact weak-focus data of (9) at z_F* under a rational law (module docstring, step 1).

    Parameters
    ----------
    problem : Problem
        The problem (its feedback subsystem must be planar and closed).
    law : FeedbackLaw
        The law; its sympy view must be a rational function N/D of z_F with D(z_F*) ≠ 0.

    Returns
    -------
    dict
        ``J``, ``P`` (sympy), ``f2``, ``f3`` (lists of sympy polynomials in d1, d2), ``N``, ``D``
        (normalized so that D(0) = 1), ``G`` (the polynomial field numerator), ``V2``, ``V3``,
        ``V4``, ``V``, ``c4`` (exact), ``W`` = ∇V·G, ``checks`` (the exact identities, all True).

    Raises
    ------
    ValueError
        "not applicable: …" when the problem or the law is outside this certificate's reach
        (raised as a private subclass, turned into a status by :func:`certify_centre_region`).
    """
    try:
        fs = feedback_subsystem(problem)
    except ValueError as exc:
        raise _NotApplicable(f"the feedback coordinates are not a closed planar subsystem ({exc})") from None
    loc = local_stability(problem, law)
    if not loc.get("centre"):
        raise _NotApplicable(f"the linearization at z_F* is not a centre ({loc.get('message')})")
    expr = law.sympy(_XT, _YT)
    if expr is None:
        raise _NotApplicable("the law has no closed form (sympy view)")
    tx, ty = (sp.Rational(float(v)) for v in fs.target)
    e = sp.together(expr.subs({_XT: tx + D1, _YT: ty + D2}))
    num, den = sp.fraction(e)
    try:
        Pn, Pd = sp.Poly(sp.expand(num), D1, D2), sp.Poly(sp.expand(den), D1, D2)
    except sp.PolynomialError:
        raise _NotApplicable("the law's closed form is not a rational function of z_F") from None
    if not (Pn.domain.is_QQ or Pn.domain.is_ZZ) or not (Pd.domain.is_QQ or Pd.domain.is_ZZ):
        raise _NotApplicable(
            "the law's closed form is not a rational function of z_F with rational coefficients"
        )
    d0 = Pd.coeff_monomial(1)
    if d0 == 0:
        raise _NotApplicable("the law's denominator vanishes at z_F*")
    N, Dn = sp.expand(Pn.as_expr() / d0), sp.expand(Pd.as_expr() / d0)
    w = sp.Matrix([tx + D1, ty + D2])
    f0 = _rat(fs.A) * w + _rat(fs.b.reshape(-1, 1))
    f1 = _rat(fs.B) * w + _rat(fs.b_u.reshape(-1, 1))
    G = [sp.expand(Dn * f0[i] + N * f1[i]) for i in range(2)]
    r = sp.expand(Dn - 1)
    inv = truncate(sum((-r) ** j for j in range(4)), (D1, D2), 3)
    ft = [truncate(G[i] * inv, (D1, D2), 3) for i in range(2)]
    fk = {k: [homogeneous_part(ft[i], (D1, D2), k) for i in range(2)] for k in range(4)}
    if any(v != 0 for v in fk[0]):
        raise _NotApplicable(f"z_F* is not an exact equilibrium of (9) under the law (f(z_F*) = {fk[0]})")
    J = sp.Matrix([[sp.diff(fk[1][i], s) for s in (D1, D2)] for i in range(2)])
    J_lin = closed_loop_jacobian(problem, law)["J"]
    if J != J_lin:
        raise _NotApplicable(
            f"internal: the series' linear part {J.tolist()} differs from the exact Jacobian {J_lin.tolist()}"
        )
    hom = solve_homological(J, fk[2], fk[3], (D1, D2))
    V = sp.expand(hom["V2"] + hom["V3"] + hom["V4"])
    W = lie_derivative(V, G, (D1, D2))
    low = [homogeneous_part(W, (D1, D2), k) for k in range(4)]
    quart = sp.expand(homogeneous_part(W, (D1, D2), 4) - hom["c4"] * hom["V2"] ** 2)
    checks = {
        "low_orders_vanish": bool(all(v == 0 for v in low)),
        "quartic_is_c4_V2_squared": bool(quart == 0),
    }
    if not all(checks.values()):
        raise _NotApplicable(f"internal: the exact identities of V̇ fail ({checks})")
    return {
        "J": J,
        "P": hom["P"],
        "f2": fk[2],
        "f3": fk[3],
        "N": N,
        "D": Dn,
        "G": G,
        "V2": hom["V2"],
        "V3": hom["V3"],
        "V4": hom["V4"],
        "V": V,
        "c4": hom["c4"],
        "W": W,
        "checks": checks,
        "target": (tx, ty),
    }


# ---------------------------------------------------------------------------------------------
# a restricted parser for stored polynomials
# ---------------------------------------------------------------------------------------------

_MAX_POLY_TEXT = 200_000
_MAX_POLY_NODES = 20_000
_MAX_POLY_DIGITS = 4_000


def parse_polynomial(text: Any, where: str = "V") -> sp.Expr:
    """A polynomial in ``d1``, ``d2`` with rational coefficients from text, never evaluated as code.

    The grammar (an :func:`ast.parse` tree walked node by node): integer literals (at most
    4000 digits), the names ``d1`` and ``d2``, binary +, −, ×, /, unary ±, and ``**`` with a
    literal integer exponent 0…16; a division's right side must be a number.

    Parameters
    ----------
    text : str
        The polynomial, e.g. ``"3*d1**2/4 - d1*d2 + d2**2"``.
    where : str
        Name for messages.

    Returns
    -------
    sympy.Expr
        The polynomial (exact rationals).

    Raises
    ------
    ValueError
        One line naming ``where`` and the offending part.
    """
    if not isinstance(text, str):
        raise ValueError(f"{where} must be a string (a polynomial in d1, d2); got {type(text).__name__}")
    if len(text) > _MAX_POLY_TEXT:
        raise ValueError(f"{where}: the polynomial text is longer than {_MAX_POLY_TEXT} characters")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{where}: not a polynomial ({exc.msg})") from None
    count = [0]
    names = {"d1": D1, "d2": D2}

    def walk(node: ast.AST) -> sp.Expr:
        count[0] += 1
        if count[0] > _MAX_POLY_NODES:
            raise ValueError(f"{where}: more than {_MAX_POLY_NODES} syntax nodes")
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant) and type(node.value) is int:
            if len(str(abs(node.value))) > _MAX_POLY_DIGITS:
                raise ValueError(f"{where}: an integer of more than {_MAX_POLY_DIGITS} digits")
            return sp.Integer(node.value)
        if isinstance(node, ast.Name) and node.id in names:
            return names[node.id]
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            v = walk(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.Pow):
                ex = node.right
                if not (isinstance(ex, ast.Constant) and type(ex.value) is int and 0 <= ex.value <= 16):
                    raise ValueError(f"{where}: an exponent must be an integer literal 0…16")
                return walk(node.left) ** ex.value
            a, b = walk(node.left), walk(node.right)
            if isinstance(node.op, ast.Add):
                return a + b
            if isinstance(node.op, ast.Sub):
                return a - b
            if isinstance(node.op, ast.Mult):
                return a * b
            if isinstance(node.op, ast.Div):
                if not (b.is_Rational and b != 0):
                    raise ValueError(f"{where}: a division must be by a nonzero number")
                return a / b
        raise ValueError(f"{where}: {type(node).__name__} is not allowed in a polynomial")

    out = sp.expand(walk(tree))
    try:
        P = sp.Poly(out, D1, D2)
    except sp.PolynomialError:
        raise ValueError(f"{where}: not a polynomial in d1, d2") from None
    if not (P.domain.is_QQ or P.domain.is_ZZ) or P.total_degree() > 16:
        raise ValueError(f"{where}: expected rational coefficients and degree ≤ 16")
    return out


# ---------------------------------------------------------------------------------------------
# polar and Cartesian interval tests
# ---------------------------------------------------------------------------------------------


def _choose_T(P: sp.Matrix) -> sp.Matrix:
    """A rational T with T'PT ≈ I (T = (L')⁻¹, P = LL', entries rounded to 2⁻⁴⁰)."""
    Pf = np.array(P.tolist(), dtype=float)
    Lc = np.linalg.cholesky(Pf)
    Tf = np.linalg.inv(Lc.T)
    return sp.Matrix([[sp.Rational(Fraction(float(v)).limit_denominator(2**40)) for v in row] for row in Tf])


def _polar(expr: sp.Expr, T: sp.Matrix, shift: int) -> sp.Expr:
    """expr(ρ T(c, s)) / ρ^shift as a polynomial in (ρ, c, s); its parts of degree < shift must vanish."""
    e0 = T[0, 0] * _C + T[0, 1] * _S
    e1 = T[1, 0] * _C + T[1, 1] * _S
    P = sp.Poly(sp.expand(expr), D1, D2)
    out = sp.Integer(0)
    for k in range(P.total_degree() + 1):
        hk = homogeneous_part(expr, (D1, D2), k)
        if hk == 0:
            continue
        if k < shift:
            raise ValueError(f"the polynomial has a nonzero part of degree {k} < {shift}")
        out += _RHO ** (k - shift) * sp.expand(hk.subs({D1: e0, D2: e1}, simultaneous=True))
    return sp.expand(out)


def _trig_numpy(tlo: np.ndarray, thi: np.ndarray) -> tuple[Interval, Interval]:
    """Enclosures of cos 2πt and sin 2πt over [tlo, thi] (dyadic t; libm values padded by 1e−15)."""
    pl, ph = 2 * np.pi * tlo, 2 * np.pi * thi

    def hits(a: float) -> np.ndarray:  # an integer k with tlo ≤ k + a ≤ thi
        return np.floor(thi - a) >= np.ceil(tlo - a)

    pad = 1e-15
    out = []
    for fn, top, bottom in ((np.cos, 0.0, 0.5), (np.sin, 0.25, 0.75)):
        a, b = fn(pl), fn(ph)
        lo = np.where(hits(bottom), -1.0, np.minimum(a, b) - pad)
        hi = np.where(hits(top), 1.0, np.maximum(a, b) + pad)
        out.append(Interval(np.maximum(lo, -1.0), np.minimum(hi, 1.0)))
    return out[0], out[1]


@dataclass(frozen=True)
class _Compiled:
    """The interval functions of one law's weak-focus data (numpy back end)."""

    polar: Any  # (ρ, c, s) -> [Φ, Ψ, D, ∂ρΦ, ∂tΦ, ∂ρΨ, ∂tΨ]
    cart: Any  # (d1, d2) -> [W, ∂₁W, ∂₂W, V, D, |T⁻¹δ|²]


def _polar_exprs(V: sp.Expr, W: sp.Expr, Dn: sp.Expr, T: sp.Matrix) -> list[sp.Expr]:
    """[Φ, Ψ, D, ∂ρΦ, ∂Φ/∂t / 2π, ∂ρΨ, ∂Ψ/∂t / 2π] in (ρ, c, s) (∂/∂t = 2π(−s ∂/∂c + c ∂/∂s))."""
    Phi, Psi, Dp = _polar(W, T, 4), _polar(V, T, 2), _polar(Dn, T, 0)

    def dt(e: sp.Expr) -> sp.Expr:
        return sp.expand(-_S * sp.diff(e, _C) + _C * sp.diff(e, _S))

    return [Phi, Psi, Dp, sp.expand(sp.diff(Phi, _RHO)), dt(Phi), sp.expand(sp.diff(Psi, _RHO)), dt(Psi)]


def _compile(V: sp.Expr, W: sp.Expr, Dn: sp.Expr, T: sp.Matrix) -> tuple[_Compiled, dict[str, sp.Expr]]:
    polar = _polar_exprs(V, W, Dn, T)
    Ti = T.inv()
    y = Ti * sp.Matrix([D1, D2])
    rho2 = sp.expand(y[0] ** 2 + y[1] ** 2)
    cart = [W, sp.expand(sp.diff(W, D1)), sp.expand(sp.diff(W, D2)), V, Dn, rho2]
    Phi, Psi, Dp = polar[:3]
    comp = _Compiled(polar=compile_interval(polar, (_RHO, _C, _S)), cart=compile_interval(cart, (D1, D2)))
    return comp, {"Phi": Phi, "Psi": Psi, "Dp": Dp, "rho2": rho2}


def _polar_tests(
    comp: _Compiled, R: float, grid: dict[str, Any], leaves: np.ndarray
) -> dict[str, np.ndarray]:
    slo, shi, tlo, thi = _leaf_boxes(grid, leaves)
    rho = Interval(slo * R, shi * R)  # R a power of two: exact
    C, S = _trig_numpy(tlo, thi)
    rm, tm = 0.5 * (slo + shi) * R, 0.5 * (tlo + thi)  # dyadic: exact
    Cm, Sm = _trig_numpy(tm, tm)
    two_pi = Interval(
        np.full(len(tm), np.nextafter(2 * np.pi, 0)), np.full(len(tm), np.nextafter(2 * np.pi, 7))
    )
    with np.errstate(all="ignore"):
        Phi, Psi, Dp, Phr, Pht, Psr, Pst = comp.polar(rho, C, S)
        at_m = comp.polar(Interval.point(rm), Cm, Sm)
        drho, dtt = rho - Interval.point(rm), Interval(tlo, thi) - Interval.point(tm)
        # centered (mean-value) forms in (ρ, t), intersected with the naive enclosures
        Phi = Phi.intersect(at_m[0] + Phr * drho + two_pi * Pht * dtt)
        Psi = Psi.intersect(at_m[1] + Psr * drho + two_pi * Pst * dtt)
    ok = (Phi.hi < 0) & (Psi.lo > 0) & (Dp.lo > 0)
    return {"pass": ok, "slo": slo, "slack": np.where(ok, np.minimum(-Phi.hi, Psi.lo), 0.0)}


def _cell_tests(comp: _Compiled, grid: dict[str, Any], leaves: np.ndarray) -> dict[str, np.ndarray]:
    xlo, xhi, ylo, yhi = _leaf_boxes(grid, leaves)
    X, Y = Interval(xlo, xhi), Interval(ylo, yhi)
    mx, my = 0.5 * (xlo + xhi), 0.5 * (ylo + yhi)  # dyadic: exact
    with np.errstate(all="ignore"):
        W, Wx, Wy, V, Dn, r2 = comp.cart(X, Y)
        Wm = comp.cart(Interval.point(mx), Interval.point(my))[0]
        Wc = Wm + Wx * (X - Interval.point(mx)) + Wy * (Y - Interval.point(my))
    w_hi = np.minimum(W.hi, Wc.hi)
    v_lo = np.where(np.isnan(V.lo), -np.inf, V.lo)
    passed = (w_hi < 0) & (Dn.lo > 0) & (v_lo > 0)
    return {"v_lo": v_lo, "w_hi": w_hi, "d_lo": Dn.lo, "r2_hi": r2.hi, "passed": passed}


def _children(leaves: np.ndarray) -> np.ndarray:
    lev, i, j = leaves[:, 0] + 1, 2 * leaves[:, 1], 2 * leaves[:, 2]
    return np.concatenate([np.stack([lev, i + di, j + dj], axis=1) for di in (0, 1) for dj in (0, 1)])


def _boundary(grid: dict[str, Any], leaves: np.ndarray) -> np.ndarray:
    lev, i, j = leaves[:, 0], leaves[:, 1], leaves[:, 2]
    n = grid["nx"] * (np.int64(1) << lev)
    return (i == 0) | (j == 0) | (i == n - 1) | (j == n - 1)


# ---------------------------------------------------------------------------------------------
# the certificate
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CentreRegionCertificate:
    """What :func:`certify_centre_region` proved (module docstring).

    Attributes
    ----------
    status : str
        ``"certified"``, ``"failed"`` (an unstable weak focus c₄ > 0, or no positive level) or
        ``"not applicable"`` (no centre, a law without a rational closed form, c₄ = 0).
    message : str
        What is proved, or why not.
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law.
    V : str
        V = V₂ + V₃ + V₄ as text, a polynomial in d1, d2 (δ = z_F − z_F* = (d1, d2)).
    c4 : str
        The weak-focus coefficient (exact rational, as text): V̇ = c₄V₂² + O(|δ|⁵).
    level : float or None
        The certified level c.
    rho0 : float or None
        The radius of the polar disk E = {|T⁻¹δ| ≤ ρ₀}.
    T : list of list of str
        The rational matrix of the polar coordinates δ = ρT(cos φ, sin φ).
    P : list of list of str
        V₂ = δ'Pδ (exact).
    polar_grid, grid : dict
        The polar grid (s = ρ/R, t = φ/2π on [0, 1]², ``R``) and the Cartesian grid of the
        square S = [−H, H]² (``x0``, ``y0``, ``h0``, ``nx``, ``ny``).
    polar_leaves, leaves : (N, 3) int ndarray
        Boxes (level, i, j).
    polar_methods, methods : (N,) int8 ndarray
        Polar: 1 passed (Φ < 0, Ψ > 0, D > 0), 0 not needed (beyond ρ₀).  Cartesian: 3 outside
        {V ≤ c}, 4 inside the disk E, 1 passed (V̇ < 0 < V).
    solve_time_s : float
        Wall time.
    details : dict
        Numbers of the construction (cell counts, searched level, the sampled radius).
    """

    status: str
    message: str
    problem: Problem
    law: FeedbackLaw
    V: str = ""
    c4: str = ""
    level: float | None = None
    rho0: float | None = None
    T: list[list[str]] = field(default_factory=list)
    P: list[list[str]] = field(default_factory=list)
    polar_grid: dict[str, Any] = field(default_factory=dict)
    polar_leaves: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    polar_methods: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    grid: dict[str, Any] = field(default_factory=dict)
    leaves: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    methods: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    solve_time_s: float = 0.0
    details: dict[str, Any] = field(default_factory=dict)

    kind = REGION_KIND

    @property
    def ok(self) -> bool:
        """Whether a region is certified."""
        return self.status == "certified"

    def V_expr(self) -> sp.Expr:
        """V parsed from its text (:func:`parse_polynomial`).

        Returns
        -------
        sympy.Expr
        """
        return parse_polynomial(self.V, "V")

    def contains(self, z: Any) -> np.ndarray:
        """Whether the points ``z`` (rows (z_F1, z_F2)) lie in K = {δ ∈ S : V(δ) ≤ c}.

        Parameters
        ----------
        z : array_like
            Points, shape (..., 2).

        Returns
        -------
        ndarray of bool
        """
        pts = np.asarray(z, dtype=float)
        if not self.ok or self.level is None:
            return np.zeros(pts.shape[:-1], dtype=bool)
        d = pts - np.asarray(self.law.target)
        H = self.grid["h0"] * self.grid["nx"] / 2
        Vf = sp.lambdify((D1, D2), self.V_expr(), "numpy")
        inside = (np.abs(d[..., 0]) <= H) & (np.abs(d[..., 1]) <= H)
        return inside & (np.asarray(Vf(d[..., 0], d[..., 1]), float) <= self.level)

    def inscribed_ellipse(self) -> dict[str, Any] | None:
        """An ellipse {δ'P_E δ ≤ c_E} ⊂ K (for plots and initial states), proved on polar boxes.

        P_E = T⁻ᵀT⁻¹, so δ'P_Eδ = ρ²; c_E = ρ₁² with ρ₁ the largest radius (a 1/64 grid of ρ₀)
        for which sup V ≤ c on the polar boxes [0, ρ₁] × [0, 2π) (numpy intervals, 256 angles)
        and ρ₁ ≤ ρ₀ (so the ellipse also lies in the proven disk E ⊂ S — checked).

        Returns
        -------
        dict or None
            ``P`` (ndarray), ``c``, ``center`` or None without a certified region.
        """
        if not self.ok or self.level is None or self.rho0 is None:
            return None
        T = sp.Matrix([[sp.Rational(v) for v in row] for row in self.T])
        Psi = compile_interval([_polar(self.V_expr(), T, 2)], (_RHO, _C, _S))
        t = np.arange(257) / 256
        C, S = _trig_numpy(t[:-1], t[1:])
        rho1 = 0.0
        for k in range(64, 0, -1):
            r = self.rho0 * k / 64
            rho_iv = Interval(np.zeros(256), np.full(256, r))
            Vup = Psi(rho_iv, C, S)[0] * Interval.point(np.full(256, r * r))
            if np.all(Vup.hi <= self.level):
                rho1 = r
                break
        if rho1 <= 0:
            return None
        Tf = np.array([[float(sp.Rational(v)) for v in row] for row in self.T])
        Ti = np.linalg.inv(Tf)
        return {"P": Ti.T @ Ti, "c": rho1 * rho1 * (1 - 1e-9), "center": np.asarray(self.law.target, float)}

    def certified_region(self) -> dict[str, Any]:
        """The certified region as data (JSON-ready).

        Returns
        -------
        dict
            ``kind`` (:data:`REGION_KIND`), ``status``, ``V``, ``level``, ``square_half_width``,
            ``center``, ``coordinates``, ``c4``, ``rho0``, ``T``, ``P`` (of V₂), ``statement`` and
            ``inscribed_ellipse`` (P_E, c_E: an ellipse inside the region, for plots and
            initial states).
        """
        out: dict[str, Any] = {"kind": REGION_KIND, "status": self.status}
        if not self.ok:
            return out
        H = self.grid["h0"] * self.grid["nx"] / 2
        ell = self.inscribed_ellipse()
        out |= {
            "V": self.V,
            "variables": "d1, d2 = z_F − z_F* (feedback coordinates minus the target)",
            "level": self.level,
            "square_half_width": H,
            "center": list(self.law.target),
            "coordinates": list(self.problem.feedback_indices),
            "c4": self.c4,
            "c4_float": float(sp.Rational(self.c4)),
            "rho0": self.rho0,
            "T": self.T,
            "P_V2": self.P,
            "inscribed_ellipse": None if ell is None else {"P": ell["P"].tolist(), "c": ell["c"]},
            "statement": (
                f"V̇ < 0 < V on K \\ {{z_F*}}, K = {{δ ∈ [−{H:g}, {H:g}]² : V(δ) ≤ {self.level:.6g}}} "
                f"(V quartic, V̇ = c₄V₂² + O(|δ|⁵), c₄ = {float(sp.Rational(self.c4)):.6g} < 0; "
                f"interval proof on {len(self.polar_leaves)} polar boxes and "
                f"{len(self.leaves)} cells): K is forward invariant and attracted to z_F*"
            ),
        }
        return out

    def verify(self) -> Verdict:
        """Re-check the certificate from the problem, the law and its public fields (module docstring).

        Returns
        -------
        Verdict
            ``verified`` and the margin (the smallest slack of a re-proved test).
        """
        return _verify(self)

    def to_dict(self, cells: bool = False) -> dict[str, Any]:
        """JSON-ready form; the boxes only with ``cells=True``.

        Parameters
        ----------
        cells : bool
            Include the polar and Cartesian boxes and methods (what
            :func:`centre_certificate_from_dict` reads back).

        Returns
        -------
        dict
        """
        v = self.verify() if self.ok else Verdict(False, None, "none", f"status {self.status!r}")
        out: dict[str, Any] = {
            "kind": REGION_KIND if self.ok else "none",
            "status": self.status,
            "ok": self.ok and v.verified,
            "message": self.message,
            "certified_region": self.certified_region(),
            "V": self.V,
            "c4": self.c4,
            "level": self.level,
            "rho0": self.rho0,
            "T": self.T,
            "P": self.P,
            "polar_grid": dict(self.polar_grid),
            "grid": dict(self.grid),
            "n_polar_boxes": int(len(self.polar_leaves)),
            "n_cells": int(len(self.leaves)),
            "solve_time_s": self.solve_time_s,
            "details": self.details,
            "verified": v.verified,
            "verification": v.to_dict(),
        }
        if cells:
            out |= {
                "polar_leaves": self.polar_leaves.tolist(),
                "polar_methods": self.polar_methods.tolist(),
                "leaves": self.leaves.tolist(),
                "methods": self.methods.tolist(),
            }
        return out


def _polar_search(
    comp: _Compiled, pgrid: dict[str, Any], depth: int, rs: float, cap: float | None = None
) -> tuple[float, np.ndarray, np.ndarray, int]:
    """Polar boxes refined where they fail; ρ₀ (just below the smallest ρ of a box that failed),
    the tiling, its methods and the boxes evaluated.  With ``cap``, boxes entirely beyond it are
    not evaluated (marked not needed) and ρ₀ ≤ cap."""
    R = pgrid["R"]
    n = pgrid["nx"]
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    active = np.stack([np.zeros(n * n, dtype=np.int64), ii.ravel(), jj.ravel()], axis=1)
    done: list[np.ndarray] = []
    skipped: list[np.ndarray] = []
    fail = np.zeros((0, 3), dtype=np.int64)
    fail_s = np.zeros(0)
    n_eval = 0
    limit = rs / R if cap is None else cap / R
    while len(active):
        if cap is not None:
            beyond = _leaf_boxes(pgrid, active)[0] * R > cap
            skipped.append(active[beyond])
            active = active[~beyond]
        n_eval += len(active)
        r = _polar_tests(comp, R, pgrid, active)
        done.append(active[r["pass"]])
        fail = np.concatenate([fail, active[~r["pass"]]])
        fail_s = np.concatenate([fail_s, r["slo"][~r["pass"]]])
        at_max = fail[:, 0] >= depth
        s_star = float(np.min(fail_s[at_max])) if np.any(at_max) else math.inf
        # a box beyond the sampled radius where Φ ≥ 0 (or Ψ ≤ 0) cannot enlarge ρ₀: not refined
        ref = np.flatnonzero(~at_max & (fail_s < min(s_star, limit)))
        if not len(ref) or n_eval > 60000:
            break
        active = _children(fail[ref])
        keep = np.ones(len(fail), dtype=bool)
        keep[ref] = False
        fail, fail_s = fail[keep], fail_s[keep]
    s0 = float(np.min(fail_s)) if len(fail_s) else 1.0
    rho0 = R * s0 * (1 - 2.0**-20)
    if cap is not None:
        rho0 = min(rho0, cap)
    passed = np.concatenate(done) if done else np.zeros((0, 3), dtype=np.int64)
    rest = np.concatenate(skipped + [fail])
    leaves = np.concatenate([passed, rest])
    methods = np.concatenate(
        [np.full(len(passed), POLAR_PASSED, dtype=np.int8), np.full(len(rest), POLAR_NONE, dtype=np.int8)]
    )
    return rho0, leaves, methods, n_eval


def _sample_radius(
    Phi: sp.Expr, Psi: sp.Expr, Dp: sp.Expr, r_max: float, n_dir: int = 256, n_rad: int = 400
) -> float:
    """The smallest sampled ρ where Φ ≥ 0, Ψ ≤ 0 or D ≤ 0 (numpy; only to size the polar grid)."""
    f = sp.lambdify((_RHO, _C, _S), [Phi, Psi, Dp], "numpy")
    t = np.linspace(0, 1, n_dir, endpoint=False)
    r = np.geomspace(1e-6 * r_max, r_max, n_rad)
    Rg, Tg = np.meshgrid(r, t, indexing="ij")
    with np.errstate(all="ignore"):
        a, b, d = (
            np.broadcast_to(np.asarray(v, float), Rg.shape)
            for v in f(Rg, np.cos(2 * np.pi * Tg), np.sin(2 * np.pi * Tg))
        )
    bad = ~((a < 0) & (b > 0) & (d > 0))
    rows = np.flatnonzero(bad.any(axis=1))
    return float(r[rows[0]]) if len(rows) else float(r_max)


def certify_centre_region(
    problem: Problem,
    law: FeedbackLaw,
    *,
    level: float | None = None,
    n0: int = 32,
    max_depth: int = 9,
    max_cells: int = 200000,
    polar_n0: int = 16,
    polar_depth: int = 7,
    batch: int = 4096,
) -> CentreRegionCertificate:
    """Certify a region of attraction of z_F* for (9) in the centre case (module docstring).

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law (a rational closed form).
    level : float or None
        A level c to prove (``failed`` when it does not check); None: the largest the cells
        prove.
    n0 : int
        Cells per side of the Cartesian level-0 grid (a power of two).
    max_depth : int
        Cartesian bisection levels.
    max_cells : int
        Budget of evaluated Cartesian cells.
    polar_n0 : int
        Boxes per side of the polar level-0 grid (a power of two).
    polar_depth : int
        Polar bisection levels.
    batch : int
        Failing cells refined per round.

    Returns
    -------
    CentreRegionCertificate
        Never raises for a problem or law outside its reach: the status says so.

    Raises
    ------
    ValueError
        If an option is out of range.
    """
    t0 = time.perf_counter()
    for nm, v, lo, hi in (
        ("n0", n0, 1, 4096),
        ("max_depth", max_depth, 0, 20),
        ("polar_n0", polar_n0, 1, 1024),
        ("polar_depth", polar_depth, 0, 16),
        ("max_cells", max_cells, 1, LIMITS.max_cells),
        ("batch", batch, 1, 10**7),
    ):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or not lo <= v <= hi:
            raise ValueError(f"{nm} must be an integer in [{lo}, {hi}]; got {v!r}")
        if nm in ("n0", "polar_n0") and v & (v - 1):
            raise ValueError(f"{nm} must be a power of two; got {v}")
    if level is not None and (
        isinstance(level, bool)
        or not isinstance(level, int | float)
        or not (math.isfinite(level) and level > 0)
    ):
        raise ValueError(f"level must be a positive finite number; got {level!r}")
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a FeedbackLaw; got {type(law).__name__}")

    def result(status: str, message: str, **kw: Any) -> CentreRegionCertificate:
        return CentreRegionCertificate(
            status=status,
            message=message,
            problem=problem,
            law=law,
            solve_time_s=time.perf_counter() - t0,
            **kw,
        )

    try:
        data = centre_focus_data(problem, law)
    except _NotApplicable as exc:
        return result("not applicable", f"not applicable: {exc}")
    c4 = data["c4"]
    exact = {"V": str(data["V"]), "c4": str(c4), "P": [[str(v) for v in row] for row in data["P"].tolist()]}
    if c4 > 0:
        return result(
            "failed",
            (
                f"refused: the target is an unstable weak focus of (9) under this law "
                f"(c₄ = {float(c4):.6g} > 0: V̇ = c₄V₂² + O(|δ|⁵) with V > 0 near z_F*, so "
                "solutions near it move away)"
            ),
            **exact,
        )
    if c4 == 0:
        return result(
            "not applicable",
            (
                "not applicable: the weak-focus coefficient c₄ vanishes exactly: "
                "stability is decided at a higher order than this certificate"
            ),
            **exact,
        )
    T = _choose_T(data["P"])
    exact["T"] = [[str(v) for v in row] for row in T.tolist()]
    comp, px = _compile(data["V"], data["W"], data["D"], T)
    ell = float(law.length_scale)
    # -- the polar disk
    rs = _sample_radius(px["Phi"], px["Psi"], px["Dp"], 16.0 * ell)
    R = float(2.0 ** math.ceil(math.log2(max(rs, 1e-12))))
    pgrid = {"x0": 0.0, "y0": 0.0, "h0": 1.0 / polar_n0, "nx": polar_n0, "ny": polar_n0, "R": R}
    rho_max, p_leaves, p_methods, n_polar = _polar_search(comp, pgrid, polar_depth, rs)
    # a second, cheaper covering of a slightly smaller disk: the boxes near the largest radius are
    # many and small (Φ → 0 there), and every box meeting the disk is re-proved with mpmath.iv
    cap = 0.85 * rho_max
    rho_b, pl_b, pm_b, n_b = _polar_search(comp, pgrid, polar_depth, rs, cap=cap)
    n_polar += n_b
    if rho_b >= cap:
        rho0, p_leaves, p_methods = cap, pl_b, pm_b
    else:
        rho0 = rho_max
    if not rho0 > 0:
        return result(
            "failed",
            "no polar disk around z_F* is proved (a box at ρ = 0 fails: the interval "
            "enclosure of V̇/ρ⁴ is too wide there)",
            **exact,
        )
    # -- the Cartesian cells: the searched level from a sample, the square from the level
    Vf = sp.lambdify((D1, D2), [data["V"], data["W"], data["D"]], "numpy")
    th = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    rr = np.concatenate([np.geomspace(1e-3 * rho0, rho0, 40), np.geomspace(rho0, 16.0 * ell, 800)[1:]])
    dx, dy = np.outer(rr, np.cos(th)), np.outer(rr, np.sin(th))
    with np.errstate(all="ignore"):
        Vs, Ws, Ds = (np.broadcast_to(np.asarray(v, float), dx.shape) for v in Vf(dx, dy))
    bad = ~((Ws < 0) & (Vs > 0) & (Ds > 0))
    first_bad = np.where(bad.any(axis=0), np.argmax(bad, axis=0), len(rr))
    good_ray = np.arange(len(rr))[:, None] < first_bad[None, :]
    ext0 = float(np.max(np.where(good_ray, np.maximum(np.abs(dx), np.abs(dy)), 0.0)))
    H = float(2.0 ** math.ceil(math.log2(1.25 * max(ext0, rho0))))
    while True:  # the square: the sampled bad points in it must have V > 0 (else halve it)
        in_sq = (np.abs(dx) <= H) & (np.abs(dy) <= H)
        C_s = float(np.min(Vs[bad & in_sq])) if np.any(bad & in_sq) else float(np.max(Vs[in_sq]))
        if C_s > 0 or H < rho0 / 4:
            break
        H /= 2
    C = float(level) if level is not None else C_s
    grid = {"x0": -H, "y0": -H, "h0": 2 * H / n0, "nx": n0, "ny": n0}
    ii, jj = np.meshgrid(np.arange(n0), np.arange(n0), indexing="ij")
    active = np.stack([np.zeros(n0 * n0, dtype=np.int64), ii.ravel(), jj.ravel()], axis=1)
    done: list[np.ndarray] = []
    done_m: list[np.ndarray] = []
    fail = np.zeros((0, 3), dtype=np.int64)
    fail_v = np.zeros(0)
    n_eval, budget_hit = 0, False
    while len(active):
        n_eval += len(active)
        r = _cell_tests(comp, grid, active)
        in_disk = r["r2_hi"] <= rho0 * rho0
        ok = (r["v_lo"] > C) | in_disk | r["passed"]
        meth = np.where(in_disk, CELL_DISK, np.where(r["v_lo"] > C, CELL_OUTSIDE, CELL_PASSED))
        done.append(active[ok])
        done_m.append(meth[ok].astype(np.int8))
        fail = np.concatenate([fail, active[~ok]])
        fail_v = np.concatenate([fail_v, r["v_lo"][~ok]])
        if not len(fail):
            break
        at_max = fail[:, 0] >= max_depth
        c_star = float(np.min(fail_v[at_max])) if np.any(at_max) else math.inf
        ref = np.flatnonzero(~at_max & (fail_v < c_star))
        if level is not None and c_star <= C:
            break
        if not len(ref) or n_eval + 4 * min(batch, len(ref)) > max_cells:
            budget_hit = bool(len(ref))
            break
        order = ref[np.argsort(fail_v[ref], kind="stable")][:batch]
        active = _children(fail[order])
        keep = np.ones(len(fail), dtype=bool)
        keep[order] = False
        fail, fail_v = fail[keep], fail_v[keep]
    leaves = np.concatenate(done + [fail]) if done else fail
    methods = np.concatenate(done_m + [np.full(len(fail), CELL_NONE, dtype=np.int8)])
    r_all = _cell_tests(comp, grid, leaves)
    bd = _boundary(grid, leaves)
    c_bd = float(np.min(r_all["v_lo"][bd]))
    c_fail = float(np.min(fail_v)) if len(fail_v) else math.inf
    limit = min(c_bd, c_fail)
    details = {
        "polar_boxes_evaluated": int(n_polar),
        "cells_evaluated": int(n_eval),
        "searched_level": C,
        "sampled_level": C_s,
        "sampled_polar_radius": rs,
        "square_half_width": H,
        "max_depth": max_depth,
        "n0": n0,
        "budget_exhausted": budget_hit,
        "c4_float": float(c4),
        "inf_V_on_boundary": c_bd,
        "inf_V_failing": c_fail,
        "checks": data["checks"],
    }
    kw = dict(
        exact,
        polar_grid=pgrid,
        polar_leaves=p_leaves,
        polar_methods=p_methods,
        grid=grid,
        leaves=leaves,
        methods=methods,
        rho0=rho0,
        details=details,
    )
    if level is not None:
        if not limit > C:
            return result(
                "failed",
                (
                    f"refused: V̇ < 0 < V on {{δ ∈ S : V ≤ {C:.6g}}} is not proved (a cell that "
                    f"fails or touches ∂S has inf V = {limit:.6g} ≤ the level)"
                ),
                **kw,
            )
        c = C
    else:
        c = min(C, float(np.nextafter(limit, -math.inf)) * (1 - 1e-12)) if math.isfinite(limit) else C
        if not c > 0:
            return result("failed", "no positive level is proved (a failing cell touches the target)", **kw)
    m = np.where(methods == CELL_NONE, CELL_OUTSIDE, methods)
    m = np.where((m == CELL_PASSED) & (r_all["v_lo"] > c), CELL_OUTSIDE, m).astype(np.int8)
    kw["methods"] = m
    return result(
        "certified",
        (
            f"asymptotic stability of the weak focus z_F* (c₄ = {float(c4):.6g} < 0, exact) "
            f"with the region {{δ ∈ [−{H:g}, {H:g}]² : V(δ) ≤ {c:.6g}}}, V the quartic "
            f"weak-focus Lyapunov function (V̇ < 0 < V proved on {len(p_leaves)} polar boxes "
            f"and {len(leaves)} cells)"
        ),
        level=c,
        **kw,
    )


# ---------------------------------------------------------------------------------------------
# verification
# ---------------------------------------------------------------------------------------------


def _trig_mpmath(tlo: float, thi: float) -> tuple[Any, Any]:
    from mpmath import iv  # mpmath.iv only for the independent re-check

    t = iv.mpf([tlo, thi])
    ph = 2 * iv.pi * t
    return iv.cos(ph), iv.sin(ph)


def _verify(cert: CentreRegionCertificate) -> Verdict:
    method = (
        "exact (sympy): J a centre, f₂, f₃ and c₄ recomputed from the law's closed form, V's homological "
        "identities L_J V₂ = 0, L_J V₃ = −∇V₂·f₂, L_J V₄ + ∇V₂·f₃ + ∇V₃·f₂ = c₄V₂²; mpmath.iv on every "
        "polar box meeting the disk (Φ < 0, Ψ > 0, D > 0); numpy outward-rounded intervals on every "
        "Cartesian cell (its stated test) and inf V > c on the cells touching ∂S"
    )
    if cert.status != "certified":
        return Verdict(False, None, "none", f"nothing to verify: status {cert.status!r}")
    c, rho0 = cert.level, cert.rho0
    if not (
        isinstance(c, float)
        and math.isfinite(c)
        and c > 0
        and isinstance(rho0, float)
        and math.isfinite(rho0)
        and rho0 > 0
    ):
        return Verdict(False, None, method, "the level or ρ₀ is missing or not positive")
    try:
        data = centre_focus_data(cert.problem, cert.law)
    except _NotApplicable as exc:
        return Verdict(False, None, method, f"the law's weak-focus data: {exc}")
    try:
        V = parse_polynomial(cert.V, "V")
        c4 = sp.Rational(cert.c4)
        T = sp.Matrix([[sp.Rational(v) for v in row] for row in cert.T])
        P = sp.Matrix([[sp.Rational(v) for v in row] for row in cert.P])
    except (ValueError, TypeError, SyntaxError) as exc:
        return Verdict(False, None, method, f"a field does not parse: {str(exc)[:160]}")
    if T.shape != (2, 2) or T.det() == 0 or P.shape != (2, 2):
        return Verdict(False, None, method, "T is not an invertible 2 × 2 matrix")
    J, f2, f3 = data["J"], data["f2"], data["f3"]
    sym = (D1, D2)
    V2, V3, V4 = (homogeneous_part(V, sym, k) for k in (2, 3, 4))
    lin = (J[0, 0] * D1 + J[0, 1] * D2, J[1, 0] * D1 + J[1, 1] * D2)
    checks = {
        "V has degrees 2…4 only": sp.expand(V - V2 - V3 - V4) == 0,
        "V2 = δ'Pδ with P ≻ 0": sp.expand(V2 - (sp.Matrix([D1, D2]).T * P * sp.Matrix([D1, D2]))[0]) == 0
        and P[0, 0] > 0
        and P.det() > 0
        and P == P.T,
        "L_J V2 = 0": lie_derivative(V2, lin, sym) == 0,
        "L_J V3 = −∇V2·f2": sp.expand(lie_derivative(V3, lin, sym) + lie_derivative(V2, f2, sym)) == 0,
        "L_J V4 + ∇V2·f3 + ∇V3·f2 = c4 V2²": sp.expand(
            lie_derivative(V4, lin, sym)
            + lie_derivative(V2, f3, sym)
            + lie_derivative(V3, f2, sym)
            - c4 * V2**2
        )
        == 0,
        "c4 = the recomputed c4 < 0": c4 == data["c4"] and c4 < 0,
    }
    checks = {k: bool(v) for k, v in checks.items()}
    if not all(checks.values()):
        bad = [k for k, v in checks.items() if not v]
        return Verdict(
            False, None, method, f"exact identities fail: {', '.join(bad)}", details={"checks": checks}
        )
    W = lie_derivative(V, data["G"], sym)
    # -- Cartesian cells (first: the cheaper test)
    margin = math.inf
    try:
        g = {
            k: (int(cert.grid[k]) if k in ("nx", "ny") else float(cert.grid[k]))
            for k in ("x0", "y0", "h0", "nx", "ny")
        }
    except (KeyError, TypeError, ValueError) as exc:
        return Verdict(False, None, method, f"bad grid: {exc}")
    H = g["h0"] * g["nx"] / 2
    if not (g["nx"] == g["ny"] and g["x0"] == -H and g["y0"] == -H):
        return Verdict(False, None, method, "the grid is not a square centred at z_F*")
    leaves = np.asarray(cert.leaves, dtype=np.int64)
    methods = np.asarray(cert.methods, dtype=np.int64)
    if leaves.ndim != 2 or leaves.shape[1] != 3 or methods.shape != (len(leaves),) or not len(leaves):
        return Verdict(False, None, method, "cells malformed")
    ok, why = _check_tiling(g, leaves)
    if not ok:
        return Verdict(False, None, method, f"the cells do not tile the square: {why}")
    comp, _ = _compile(V, W, data["D"], T)
    r = _cell_tests(comp, g, leaves)
    good = np.where(
        methods == CELL_OUTSIDE,
        r["v_lo"] > c,
        np.where(
            methods == CELL_DISK,
            r["r2_hi"] <= rho0 * rho0,
            np.where(methods == CELL_PASSED, r["passed"], False),
        ),
    )
    bd = _boundary(g, leaves)
    good &= ~bd | (r["v_lo"] > c)
    if not np.all(good):
        k = int(np.flatnonzero(~good)[0])
        return Verdict(
            False,
            None,
            method,
            f"cell {leaves[k].tolist()} (method {int(methods[k])}) does not re-check",
            details={"failed_cells": int(np.sum(~good))},
        )
    pas = methods == CELL_PASSED
    if np.any(pas):
        margin = min(margin, float(np.min(-r["w_hi"][pas])))
    # -- polar boxes: tiling, then mpmath.iv on every box that meets the disk ρ ≤ ρ₀
    try:
        pg = {
            k: (int(cert.polar_grid[k]) if k in ("nx", "ny") else float(cert.polar_grid[k]))
            for k in ("x0", "y0", "h0", "nx", "ny", "R")
        }
    except (KeyError, TypeError, ValueError) as exc:
        return Verdict(False, None, method, f"bad polar grid: {exc}")
    if not (
        pg["x0"] == 0
        and pg["y0"] == 0
        and pg["nx"] == pg["ny"]
        and pg["h0"] * pg["nx"] == 1.0
        and pg["R"] > 0
        and math.frexp(pg["R"])[0] == 0.5
    ):
        return Verdict(False, None, method, "the polar grid is not [0, 1]² with R a power of two")
    pl = np.asarray(cert.polar_leaves, dtype=np.int64)
    pm = np.asarray(cert.polar_methods, dtype=np.int64)
    if pl.ndim != 2 or pl.shape[1] != 3 or pm.shape != (len(pl),) or not len(pl):
        return Verdict(False, None, method, "polar boxes malformed")
    ok, why = _check_tiling(pg, pl)
    if not ok:
        return Verdict(False, None, method, f"the polar boxes do not tile [0, 1]²: {why}")
    slo, shi, tlo, thi = _leaf_boxes(pg, pl)
    meets = slo * pg["R"] <= rho0
    if not np.all(pm[meets] == POLAR_PASSED):
        return Verdict(False, None, method, "a polar box meeting the disk is not marked passed")
    from mpmath import iv  # mpmath.iv only for the independent re-check

    exprs = _polar_exprs(V, W, data["D"], T)
    fn = compile_mpmath_iv(exprs, (_RHO, _C, _S))
    fn_mid = compile_mpmath_iv(exprs[:2], (_RHO, _C, _S))

    def meet(a: Any, b: Any) -> Any:
        return iv.mpf([max(a.a, b.a), min(a.b, b.b)])

    for k in np.flatnonzero(meets):
        Cc, Ss = _trig_mpmath(float(tlo[k]), float(thi[k]))
        rlo, rhi = float(slo[k]) * pg["R"], float(shi[k]) * pg["R"]
        rm, tm = 0.5 * (rlo + rhi), 0.5 * (float(tlo[k]) + float(thi[k]))
        rho, tt = iv.mpf([rlo, rhi]), iv.mpf([float(tlo[k]), float(thi[k])])
        Phi, Psi, Dp, Phr, Pht, Psr, Pst = fn(rho, Cc, Ss)
        Cm, Sm = _trig_mpmath(tm, tm)
        m = fn_mid(iv.mpf(rm), Cm, Sm)
        two_pi = 2 * iv.pi
        Phi = meet(Phi, m[0] + Phr * (rho - rm) + two_pi * Pht * (tt - tm))
        Psi = meet(Psi, m[1] + Psr * (rho - rm) + two_pi * Pst * (tt - tm))
        if not (Phi.b < 0 and Psi.a > 0 and Dp.a > 0):
            return Verdict(
                False,
                None,
                method,
                f"polar box {pl[k].tolist()} does not re-prove (Φ < 0, Ψ > 0, D > 0) with mpmath.iv",
            )
        margin = min(margin, float(-Phi.b), float(Psi.a))
    return Verdict(
        True,
        margin,
        method,
        "",
        details={
            "polar_boxes_checked": int(np.sum(meets)),
            "cells": int(len(leaves)),
            "cells_passed": int(np.sum(pas)),
            "cells_in_disk": int(np.sum(methods == CELL_DISK)),
            "cells_outside": int(np.sum(methods == CELL_OUTSIDE)),
            "checks": checks,
        },
    )


def centre_certificate_from_dict(
    problem: Problem, law: FeedbackLaw, data: dict[str, Any]
) -> CentreRegionCertificate:
    """Rebuild a centre-case certificate from ``to_dict(cells=True)`` output, to be re-verified.

    Nothing in ``data`` is believed: ``verify()`` recomputes every check against ``problem``
    and ``law``; V is parsed by :func:`parse_polynomial` there.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law.
    data : dict
        The stored certificate.

    Returns
    -------
    CentreRegionCertificate
        With status ``"certified"`` claimed; call ``verify()``.

    Raises
    ------
    ValueError
        If a key is missing or malformed.
    """
    if not isinstance(data, dict):
        raise ValueError(f"a centre region certificate must be a JSON object; got {type(data).__name__}")
    keys = (
        "V",
        "c4",
        "level",
        "rho0",
        "T",
        "P",
        "polar_grid",
        "grid",
        "polar_leaves",
        "polar_methods",
        "leaves",
        "methods",
    )
    for key in keys:
        if key not in data:
            raise ValueError(f"centre region certificate lacks the key {key!r}")
    try:
        pl = np.asarray(data["polar_leaves"], dtype=np.int64).reshape(-1, 3)
        pm = np.asarray(data["polar_methods"], dtype=np.int8).ravel()
        lv = np.asarray(data["leaves"], dtype=np.int64).reshape(-1, 3)
        mt = np.asarray(data["methods"], dtype=np.int8).ravel()
        level, rho0 = float(data["level"]), float(data["rho0"])
        T = [[str(v) for v in row] for row in data["T"]]
        P = [[str(v) for v in row] for row in data["P"]]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"centre region certificate: malformed field ({str(exc)[:120]})") from None
    if len(lv) + len(pl) > LIMITS.max_cells:
        raise ValueError(
            f"centre region certificate: {len(lv) + len(pl)} boxes exceed the limit {LIMITS.max_cells}"
        )
    if not isinstance(data["grid"], dict) or not isinstance(data["polar_grid"], dict):
        raise ValueError("centre region certificate: grid and polar_grid must be objects")
    if not isinstance(data["V"], str) or not isinstance(data["c4"], str):
        raise ValueError("centre region certificate: V and c4 must be strings")
    return CentreRegionCertificate(
        status="certified",
        message="rebuilt from data; verify() re-checks it",
        problem=problem,
        law=law,
        V=data["V"],
        c4=data["c4"],
        level=level,
        rho0=rho0,
        T=T,
        P=P,
        polar_grid=dict(data["polar_grid"]),
        polar_leaves=pl,
        polar_methods=pm,
        grid=dict(data["grid"]),
        leaves=lv,
        methods=mt,
    )
