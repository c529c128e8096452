"""SOS Lyapunov certificates on an annulus for the feedback system (9), piecewise-rational laws.

Coordinates centred at the target: x̄ = x̃ − x̃*, ȳ = ỹ − ỹ* (drone: x̄ = x̃, ȳ = ỹ + r), ρ² = x̄² + ȳ².
A law whose sympy view is Piecewise((N₁/D₁, region₁), (N₂/D₂, region₂), …) with polynomial
N, D and polynomial region inequalities g ≥ 0 gives on region j the polynomial field
D_j f_j = D_j (A_FF x + b_F) + N_j B_FF x  (for the drone x̄' = u ỹ + 1, ȳ' = −u x̃).

For fixed radii 0 < ρ_in < ρ_out one SDP (linear in all unknowns) searches

    V = ε_V ρ² + m_V' Q_V m_V,  Q_V ⪰ 0,  m_V = monomials of degree 1 … d/2        (V ≥ ε_V ρ²)
    −D_j ∇V·f_j − m D_j = σ_j0 + σ_j1 (ρ² − ρ_in²) + σ_j2 (ρ_out² − ρ²) + Σ_l σ_jl g_jl     ∀j
    D_j − δ_j = τ_j0 + τ_j1 (ρ_out² − ρ²) + Σ_l τ_jl g_jl,  δ_j ≥ δ_min                   (D_j > 0)
    1 ∓ ∂V/∂x̃ = π_±0 + π_±1 (ρ_out² − ρ²)                                                 (G ≤ 1)

with all σ, τ, π SOS, maximizing m: on the ρ-annulus L_f V ≤ −m and |∂V/∂x̃| ≤ 1 on the disk,
i.e. the ratio m/G that Section 3.3 needs (2|ε₁| G < m) is maximized with G normalized to 1.
ρ_out is maximized by bisection (degree 6 starts from the degree-4 radius).  Then, for the
fixed V, two SOS programs give levels with {c_in ≤ V ≤ c_out} ⊂ {ρ_in ≤ ρ ≤ ρ_out}:

    V − c_out⁺ = s₀ + s₁(ρ² − ρ_out²)   (V ≥ c_out⁺ outside the disk),  c_out = 0.999 c_out⁺,
    c_in⁻ − V = s₀ + s₁(ρ_in² − ρ²)     (V ≤ c_in⁻ inside the inner disk), c_in = 1.001 c_in⁻.

Strict decrease at the target itself is impossible (L_f V = 0 there); the neighbourhood of the
target is the business of the local analysis (Section 3.1).  ``verify()`` rounds every Gram
matrix to rationals, rebuilds each identity in exact arithmetic from the law's exact
polynomials, absorbs the rounding residual into the free SOS term by an exact projection and
checks every Gram matrix PSD by exact LDLᵀ over ℚ.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.base import LyapunovCertificate, Verdict
from designkit.certificates.sos import (
    QQ,
    Mono,
    QPoly,
    SolveRecord,
    SOSProgram,
    exact_psd,
    monomials,
    project_gram,
    qpoly_add,
    qpoly_diff,
    qpoly_from_sympy,
    qpoly_gram,
    qpoly_mul,
    qpoly_scale,
    qpoly_to_sympy,
    qq_to_float,
    to_qq,
)
from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem

__all__ = ["PiecewisePolyField", "Region", "SOSLyapunovCertificate", "piecewise_field",
           "sos_lyapunov", "has_piecewise_rational_view"]

XB, YB = sp.symbols("xbar ybar", real=True)
_ONE: Mono = (0, 0)


@dataclass(frozen=True)
class Region:
    """One piece: the closure {g_l ≥ 0 ∀l} and the polynomial field D·f there (exact QPoly)."""

    ineqs: tuple[QPoly, ...]
    Df: tuple[QPoly, QPoly]
    D: QPoly
    description: str

    @property
    def degree(self) -> int:
        return max(sum(m) for p in (*self.Df, self.D) for m in p) if any(self.Df) else 0


@dataclass(frozen=True)
class PiecewisePolyField:
    """The feedback system (9) of a piecewise-rational law in centred coordinates (x̄, ȳ)."""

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
    """True when ``law.sympy()`` is a rational function or a Piecewise of rational branches."""
    try:
        expr = law.sympy()
    except Exception:  # noqa: BLE001
        return False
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


def _f(p: QPoly) -> dict[Mono, float]:
    return {m: qq_to_float(c) for m, c in p.items()}


def _rho2() -> dict[Mono, float]:
    return {(2, 0): 1.0, (0, 2): 1.0}


def _half_basis(deg: int, lo: int = 0) -> list[Mono]:
    return monomials(2, lo, max(deg // 2, lo))


# ---------------------------------------------------------------------------------------------
# The SDP for fixed radii
# ---------------------------------------------------------------------------------------------


class _AnnulusSDP:
    """The decrease program of the module docstring with ρ_out² a cvxpy parameter (DPP)."""

    def __init__(self, pf: PiecewisePolyField, degree: int, rho_in: float, eps_v: float,
                 delta_min: float = 1e-9, annulus: str = "product") -> None:
        import cvxpy as cp

        self.pf, self.degree, self.rho_in, self.eps_v = pf, degree, rho_in, eps_v
        def id_degree(r: Region) -> int:
            dj = degree - 1 + max((sum(m) for p in r.Df for m in p), default=0)
            dj = max(dj, max((sum(m) for m in r.D), default=0))
            return dj + dj % 2

        self.deg_ids = [id_degree(r) for r in pf.regions]
        dmax = max(max(self.deg_ids), 2 * degree) + 2
        P = SOSProgram(2, dmax)
        self.P = P
        self._taus: list[str] = []
        self.rho2 = cp.Parameter(nonneg=True, name="rho_out2")
        rho2 = _rho2()
        self.basis_V = monomials(2, 1, degree // 2)
        V = P.gram("Q_V", self.basis_V) + P.const({(2, 0): eps_v, (0, 2): eps_v})
        self.m = P.scalar("m")
        self.plan: dict[str, Any] = {"regions": []}
        for j, reg in enumerate(pf.regions):
            deg_id = self.deg_ids[j]
            Df = (_f(reg.Df[0]), _f(reg.Df[1]))
            LfV = V.diff(0).mul(Df[0]) + V.diff(1).mul(Df[1])
            lhs = -LfV - self.m.mul(_f(reg.D))
            rhs = self._free(f"s{j}_0", _half_basis(deg_id))
            if annulus == "product":
                # one multiplier of (ρ² − ρ_in²)(ρ_out² − ρ²) ≥ 0 on the annulus (smaller SDP)
                sa = P.gram(f"s{j}_ann", _half_basis(deg_id - 4))
                inner = sa.mul(rho2) - sa.mul({_ONE: rho_in**2})
                rhs = rhs + inner.scale(1.0, param=self.rho2) - inner.mul(rho2)
                ring_names = {"s_ann": f"s{j}_ann"}
            else:
                b1 = _half_basis(deg_id - 2)
                s1 = P.gram(f"s{j}_in", b1)
                rhs = rhs + s1.mul(rho2) - s1.mul({_ONE: rho_in**2})
                s2 = P.gram(f"s{j}_out", b1)
                rhs = rhs + s2.scale(1.0, param=self.rho2) - s2.mul(rho2)
                ring_names = {"s_in": f"s{j}_in", "s_out": f"s{j}_out"}
            names = []
            for l_, g in enumerate(reg.ineqs):
                dg = max(sum(m) for m in g)
                sg = P.gram(f"s{j}_g{l_}", _half_basis(deg_id - dg))
                rhs = rhs + sg.mul(_f(g))
                names.append(f"s{j}_g{l_}")
            P.identity(f"decrease_{j}", lhs - rhs)
            entry = {"lhs": f"decrease_{j}", "s0": f"s{j}_0", **ring_names, "s_g": names, "den": None}
            # denominator positivity on the region ∩ disk
            if any(sum(m) > 0 for m in reg.D):
                dD = max(sum(m) for m in reg.D)
                dD += dD % 2
                dlt = P.scalar(f"delta{j}")
                d0 = qq_to_float(reg.D.get(_ONE, QQ(0)))
                P.constraints.append(P.blocks[f"delta{j}"] >= (1e-3 * d0 if d0 > 0 else delta_min))
                rhs_d = self._free(f"t{j}_0", _half_basis(dD))
                t1 = P.gram(f"t{j}_out", _half_basis(dD - 2))
                rhs_d = rhs_d + t1.scale(1.0, param=self.rho2) - t1.mul(rho2)
                tn = []
                for l_, g in enumerate(reg.ineqs):
                    dg = max(sum(m) for m in g)
                    tg = P.gram(f"t{j}_g{l_}", _half_basis(dD - dg))
                    rhs_d = rhs_d + tg.mul(_f(g))
                    tn.append(f"t{j}_g{l_}")
                P.identity(f"den_{j}", P.const(_f(reg.D)) - dlt - rhs_d)
                entry["den"] = {"t0": f"t{j}_0", "t_out": f"t{j}_out", "t_g": tn, "delta": f"delta{j}"}
            self.plan["regions"].append(entry)
        # |∂V/∂x̃| ≤ 1 on the disk
        dgx = degree - 1 + (degree - 1) % 2
        for sgn, tag in ((1.0, "p"), (-1.0, "m")):
            p0 = self._free(f"pi{tag}_0", _half_basis(dgx))
            p1 = P.gram(f"pi{tag}_out", _half_basis(dgx - 2))
            rhs = p0 + p1.scale(1.0, param=self.rho2) - p1.mul(rho2)
            P.identity(f"grad_{tag}", P.const({_ONE: 1.0}) - V.diff(0).scale(sgn) - rhs)
        self.m_var = P.blocks["m"]
        self.m_fix = cp.Parameter(name="m_fix")
        P.build(cp.Maximize(self.m_var))
        # back-off version: m ≥ m_fix, and the free SOS terms pushed into the interior,
        # Q ⪰ τ I with τ ≤ 1 maximized (the exact projection of the verification needs room)
        # (each free Gram is Q' + τ_b I with Q' ⪰ 0, τ_b ≥ 0: no extra cones, min τ_b maximized)
        self.tau = cp.Variable(name="tau")
        extra = [P.blocks[n] >= self.tau for n in self._taus]
        self.feas = cp.Problem(cp.Maximize(self.tau), P.constraints + [c for _, c in P._eq]
                               + [self.m_var >= self.m_fix, self.tau <= 1] + extra)

    def solve(self, rho_out: float) -> SolveRecord:
        self.rho2.value = float(rho_out) ** 2
        return self.P.solve()

    def backoff(self, m_target: float) -> SolveRecord:
        """Re-solve as a feasibility problem with m ≥ m_target (interior point, PD Gram matrices)."""
        P = self.P
        saved = P._problem
        P._problem = self.feas
        self.m_fix.value = float(m_target)
        try:
            return P.solve()
        finally:
            P._problem = saved

    def _free(self, name: str, basis: list[Mono]) -> Any:
        """The free SOS term of an identity: m'(Q' + τ_b I)m with Q' ⪰ 0 and a scalar τ_b ≥ 0."""
        P = self.P
        g = P.gram(name, basis)
        tname = f"tau_{name}"
        sq: dict[Mono, float] = {}
        for b in basis:
            mm = (2 * b[0], 2 * b[1])
            sq[mm] = sq.get(mm, 0.0) + 1.0
        t = P.scalar(tname, sq)
        P.constraints.append(P.blocks[tname] >= 0)
        self._taus.append(tname)
        return g + t

    def grams(self) -> dict[str, np.ndarray]:
        """Numerical Gram matrices by block name (free terms as Q' + τ_b I)."""
        out = {n: np.array(self.P.blocks[n].value) for n in self.P.bases}
        for tname in self._taus:
            n = tname[len("tau_"):]
            out[n] = out[n] + float(self.P.blocks[tname].value) * np.eye(out[n].shape[0])
        return out

    def scalars(self) -> dict[str, float]:
        return {n: float(v.value) for n, v in self.P.blocks.items()
                if n not in self.P.bases and v.value is not None and v.ndim == 0}


def _level_sdp(V_basis: list[Mono], V: QPoly, rho: float, outer: bool) -> tuple[float | None, dict[str, Any],
                                                                                SolveRecord]:
    """c⁺ = max c with V − c = s₀ + s₁(ρ² − ρ_out²) (outer) or c⁻ = min c, c − V = s₀ + s₁(ρ_in² − ρ²)."""
    import cvxpy as cp

    deg = max(sum(m) for m in V)
    deg += deg % 2
    P = SOSProgram(2, deg + 2)
    # in the scaled coordinates q = (x̄, ȳ)/ρ: V_ρ(q) = V(ρq), ring |q|² − 1 (well conditioned)
    R = to_qq(rho, max_den=10**9)
    Vf = P.const(_f(qpoly_rescale(V, R)))
    c = P.scalar("c")
    s0 = P.gram("s0", _half_basis(deg))
    s1 = P.gram("s1", _half_basis(deg - 2))
    ring = {(2, 0): 1.0, (0, 2): 1.0, _ONE: -1.0}
    if outer:
        P.identity("level", Vf - c - s0 - s1.mul(ring))
        P.build(cp.Maximize(P.blocks["c"]))
    else:
        P.identity("level", c - Vf - s0 - s1.mul({m: -v for m, v in ring.items()}))
        P.build(cp.Minimize(P.blocks["c"]))
    rec = P.solve()
    if rec.status not in ("optimal", "optimal_inaccurate"):
        return None, {}, rec
    cval = float(P.blocks["c"].value)
    # back off and re-solve for interior Gram matrices at the backed-off level
    target = cval * (0.999 if outer else 1.001) + (0.0 if outer else 1e-12)
    fixed = cp.Problem(cp.Maximize(0), P.constraints + [cc for _, cc in P._eq]
                       + [P.blocks["c"] == target])
    P._problem = fixed
    rec2 = P.solve()
    if rec2.status not in ("optimal", "optimal_inaccurate"):
        return None, {}, rec2
    return target, {"s0": (P.bases["s0"], np.array(P.blocks["s0"].value)),
                    "s1": (P.bases["s1"], np.array(P.blocks["s1"].value)), "R": R}, rec2


def qpoly_rescale(p: QPoly, R: Any) -> QPoly:
    """p(R·q) as a polynomial in q, exactly."""
    return {m: c * R ** sum(m) for m, c in p.items()}


# ---------------------------------------------------------------------------------------------
# The certificate
# ---------------------------------------------------------------------------------------------


_DYADIC = 2**40


def _dyadic(x: float) -> Any:
    return QQ(int(round(float(x) * _DYADIC)), _DYADIC)


def _round_gram(Q: np.ndarray) -> list[list[Any]]:
    """Rounding of a numerical Gram matrix to the dyadic grid 2⁻⁴⁰ (symmetric part).

    One common denominator keeps the exact arithmetic of the verification small.
    """
    S = 0.5 * (Q + Q.T)
    n = S.shape[0]
    out = [[_dyadic(S[i, j]) for j in range(n)] for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            out[j][i] = out[i][j]
    return out


def _round_multiplier(Q: np.ndarray) -> list[list[Any]]:
    """Rounding of a multiplier Gram matrix after clipping its eigenvalues at δ > 0.

    The multipliers only need to be PSD; eigenvalues at −1e−8 (solver tolerance on forced
    singular directions) are lifted to δ = 1e−9·max(1, λ_max), the change goes into the slack,
    which the free SOS term absorbs exactly (or the verification fails, and says so).
    """
    S = 0.5 * (Q + Q.T)
    w, U = np.linalg.eigh(S)
    delta = 1e-9 * max(1.0, float(np.max(np.abs(w))))
    S = (U * np.maximum(w, delta)) @ U.T
    return _round_gram(S)


@dataclass(frozen=True, eq=False)
class SOSLyapunovCertificate(LyapunovCertificate):
    """SOS certificate of strict decrease of V on {c_in ≤ V ≤ c_out} for (9) (see module doc).

    ``data`` holds the exact ingredients: ``field`` (PiecewisePolyField), ``V_gram``
    (basis, rational Gram), ``eps_v``, ``m_exact`` (QQ), the radii and, per identity, the
    numerical Gram matrices of the multipliers.
    """

    def verify(self) -> Verdict:
        """Exact rational re-verification of every identity and Gram matrix (module docstring)."""
        try:
            return _verify_sos(self)
        except Exception as exc:  # noqa: BLE001 - a verification that cannot run is a verdict
            return Verdict(False, None, "exact rational SOS re-verification",
                           f"verification could not run: {type(exc).__name__}: {exc}")

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        d.update({k: self.data[k] for k in ("degree", "rho_in", "rho_out", "solves", "eps_v", "regions",
                                             "ratio_m_over_G", "bisection") if k in self.data})
        return d


def _verify_sos(cert: SOSLyapunovCertificate) -> Verdict:
    d = cert.data
    if "field" not in d:
        return Verdict(False, None, "exact rational SOS re-verification", cert.message or "no SOS data")
    t0 = time.perf_counter()
    pf: PiecewisePolyField = d["field"]
    basis_V, QV = d["V_gram"]
    eps_v = to_qq(d["eps_v"])
    checks: dict[str, Any] = {}
    min_piv = math.inf
    cV = exact_psd(QV)
    checks["V_gram_psd"] = cV.psd
    if not cV.psd:
        return Verdict(False, None, "exact rational SOS re-verification", f"Q_V not PSD: {cV.reason}")
    V = qpoly_add(qpoly_gram(basis_V, QV), {(2, 0): eps_v, (0, 2): eps_v})
    m = d["m_exact"]
    ri2 = d["rho_in_q"] ** 2
    ro2 = d["rho_out_q"] ** 2
    rho2 = {(2, 0): QQ(1), (0, 2): QQ(1)}
    ring_in = qpoly_add(rho2, {_ONE: -ri2})
    ring_out = qpoly_add({_ONE: ro2}, qpoly_scale(rho2, QQ(-1)))
    Vx, Vy = qpoly_diff(V, 0), qpoly_diff(V, 1)

    def sos_part(name: str) -> tuple[QPoly, float]:
        basis, Q = d["grams"][name]
        Qq = _round_multiplier(Q)
        c = exact_psd(Qq)
        if not c.psd:
            raise _NotVerified(f"multiplier {name} not PSD after rounding: {c.reason}")
        return qpoly_gram(basis, Qq), c.min_pivot

    def close(name: str, slack: QPoly) -> float:
        basis, Q = d["grams"][name]
        Qp, why = project_gram(basis, _round_gram(Q), slack)
        if Qp is None:
            raise _NotVerified(f"{name}: {why}")
        c = exact_psd(Qp)
        if not c.psd:
            raise _NotVerified(f"free SOS term {name} not PSD after exact projection: {c.reason}")
        return c.min_pivot

    try:
        for j, (reg, entry) in enumerate(zip(pf.regions, d["plan"]["regions"], strict=True)):
            LfV = qpoly_add(qpoly_mul(Vx, reg.Df[0]), qpoly_mul(Vy, reg.Df[1]))
            slack = qpoly_add(qpoly_scale(LfV, QQ(-1)), qpoly_scale(reg.D, -m))
            if "s_ann" in entry:
                s_ann, p1 = sos_part(entry["s_ann"])
                slack = qpoly_add(slack, qpoly_scale(qpoly_mul(s_ann, qpoly_mul(ring_in, ring_out)), QQ(-1)))
                pivs = [p1]
            else:
                s_in, p1 = sos_part(entry["s_in"])
                s_out, p2 = sos_part(entry["s_out"])
                slack = qpoly_add(slack, qpoly_scale(qpoly_mul(s_in, ring_in), QQ(-1)),
                                  qpoly_scale(qpoly_mul(s_out, ring_out), QQ(-1)))
                pivs = [p1, p2]
            for name, g in zip(entry["s_g"], reg.ineqs, strict=True):
                sg, pg = sos_part(name)
                slack = qpoly_add(slack, qpoly_scale(qpoly_mul(sg, g), QQ(-1)))
                pivs.append(pg)
            pivs.append(close(entry["s0"], slack))
            checks[f"decrease_{j}"] = True
            if entry["den"] is not None:
                de = entry["den"]
                delta = d["deltas"][j]
                if not delta > 0:
                    raise _NotVerified(f"denominator bound δ_{j} = {delta} is not positive")
                sl = qpoly_add(reg.D, {_ONE: -delta})
                t_out, q1 = sos_part(de["t_out"])
                sl = qpoly_add(sl, qpoly_scale(qpoly_mul(t_out, ring_out), QQ(-1)))
                for name, g in zip(de["t_g"], reg.ineqs, strict=True):
                    tg, _ = sos_part(name)
                    sl = qpoly_add(sl, qpoly_scale(qpoly_mul(tg, g), QQ(-1)))
                close(de["t0"], sl)
                checks[f"denominator_{j}"] = True
            min_piv = min(min_piv, *pivs)
        for sgn, tag in ((QQ(1), "p"), (QQ(-1), "m")):
            G = d["G_exact"]
            sl = qpoly_add({_ONE: G}, qpoly_scale(Vx, -sgn))
            p1, _ = sos_part(f"pi{tag}_out")
            sl = qpoly_add(sl, qpoly_scale(qpoly_mul(p1, ring_out), QQ(-1)))
            close(f"pi{tag}_0", sl)
            checks[f"gradient_{tag}"] = True
        # levels
        c_out, c_in = d["c_out_exact"], d["c_in_exact"]
        lev = d["level_grams"]
        # outer: V − c_out⁺ − s1 (ρ² − ρ_out²) = s0, and c_out < c_out⁺
        # in q = p/R: V(Rq) − c⁺ − s₁(|q|² − 1) = s₀ proves V ≥ c⁺ on |p| ≥ R (R = ρ_out), and
        # c⁻ − V(Rq) − s₁(1 − |q|²) = s₀ proves V ≤ c⁻ on |p| ≤ R (R = ρ_in)
        cplus = d["c_out_plus_exact"]
        if lev["outer"]["R"] ** 2 != ro2 or lev["inner"]["R"] ** 2 != ri2:
            raise _NotVerified("level programs were solved for other radii")
        s1o, _ = _sos_from((lev["outer"]["s1"][0], lev["outer"]["s1"][1]))
        unit = qpoly_add(rho2, {_ONE: QQ(-1)})
        sl = qpoly_add(qpoly_rescale(V, lev["outer"]["R"]), {_ONE: -cplus},
                       qpoly_scale(qpoly_mul(s1o, unit), QQ(-1)))
        _close_from(lev["outer"]["s0"], sl, "level_out")
        cminus = d["c_in_minus_exact"]
        s1i, _ = _sos_from(lev["inner"]["s1"])
        sl = qpoly_add({_ONE: cminus}, qpoly_scale(qpoly_rescale(V, lev["inner"]["R"]), QQ(-1)),
                       qpoly_mul(s1i, unit))
        _close_from(lev["inner"]["s0"], sl, "level_in")
        if not (cminus < c_in < c_out < cplus):
            raise _NotVerified(f"levels out of order: c_in⁻={cminus}, c_in={c_in}, c_out={c_out}, "
                               f"c_out⁺={cplus}")
        checks["levels"] = True
    except _NotVerified as exc:
        return Verdict(False, None, "exact rational SOS re-verification", str(exc),
                       {"checks": checks, "duration_s": time.perf_counter() - t0})
    mf = qq_to_float(m)
    ok = m > 0
    return Verdict(
        verified=bool(ok),
        margin=mf,
        method="Gram matrices rounded to ℚ (denominators ≤ 1e9), each identity rebuilt exactly from the "
               "law's exact polynomials, residual absorbed by exact projection into the free SOS term, "
               "every Gram matrix PSD by exact LDLᵀ over ℚ (sympy QQ)",
        message="" if ok else "m ≤ 0",
        details={"checks": checks, "m_exact": str(m), "min_multiplier_pivot": min_piv,
                 "duration_s": time.perf_counter() - t0},
    )


class _NotVerified(Exception):
    pass


def _sos_from(entry: tuple[list[Mono], np.ndarray]) -> tuple[QPoly, float]:
    basis, Q = entry
    Qq = _round_multiplier(Q)
    c = exact_psd(Qq)
    if not c.psd:
        raise _NotVerified(f"level multiplier not PSD after rounding: {c.reason}")
    return qpoly_gram(basis, Qq), c.min_pivot


def _close_from(entry: tuple[list[Mono], np.ndarray], slack: QPoly, name: str) -> None:
    basis, Q = entry
    Qp, why = project_gram(basis, _round_gram(Q), slack)
    if Qp is None:
        raise _NotVerified(f"{name}: {why}")
    c = exact_psd(Qp)
    if not c.psd:
        raise _NotVerified(f"{name}: free SOS term not PSD after projection: {c.reason}")


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------


def _fail(law: FeedbackLaw, status: str, msg: str, t0: float, **data: Any) -> SOSLyapunovCertificate:
    xt, yt = sp.symbols("xt yt", real=True)
    return SOSLyapunovCertificate(V=sp.Integer(0) * xt * yt, levels=(math.nan, math.nan), m=math.nan,
                                  G=math.nan, status=status, message=msg, method="SOS (cvxpy)",
                                  solve_time_s=time.perf_counter() - t0, law_name=law.name, data=data)


def sos_lyapunov(problem: Problem, law: FeedbackLaw, *, degree: int = 6, rho_in: float | None = None,
                 rho_max: float | None = None, rho_min: float | None = None, bisection_steps: int = 6,
                 eps_v: float | None = None, backoffs: tuple[float, ...] = (0.9, 0.5, 0.25),
                 warm_start: bool = True, m_tol: float = 1e-7, shrink_steps: int = 2,
                 shrink: float = 0.7) -> SOSLyapunovCertificate:
    """Strict SOS Lyapunov certificate on an annulus for a piecewise-rational law (module doc).

    ``degree`` ∈ {2, 4, 6, 8}: V has that degree (V ≥ ε_V ρ² by an SOS Gram).  ρ_in defaults to
    r/4; ρ_out is searched in [ρ_min, ρ_max] (default [1.5 ρ_in, 4r]): ρ_max first, then bisection
    — for degree ≥ 6 the bracket starts at the degree-4 radius (warm start).  ε_V defaults to
    0.01/max(1, ρ_max).  The optimal m is backed off (factors
    ``backoffs``) until the exact verification passes; an optimal m ≤ ``m_tol`` counts as
    infeasible (solver noise: degree 2 is provably infeasible, m* = 0).  When no back-off verifies,
    ρ_out is reduced (ρ_in + ``shrink``·(ρ_out − ρ_in), ``shrink_steps`` times) and the certificate
    rebuilt — large radii make the Gram terms ill-conditioned.  Never raises: infeasible programs,
    solver failures and failed verifications are statuses.
    """
    t0 = time.perf_counter()
    r = problem.r
    degree = int(degree)
    if degree not in (2, 4, 6, 8):
        return _fail(law, "failed", f"degree must be 2, 4, 6 or 8; got {degree}", t0)
    rin = 0.25 * r if rho_in is None else float(rho_in)
    rmax = 4.0 * r if rho_max is None else float(rho_max)
    rmin = 1.5 * rin if rho_min is None else float(rho_min)
    if not (0 < rin < rmin <= rmax):
        return _fail(law, "failed", f"need 0 < ρ_in < ρ_min ≤ ρ_max; got {rin}, {rmin}, {rmax}", t0)
    # Programs are solved in the original centred coordinates (scale 1): rescaling to the unit disk
    # multiplies the steep rational branches' coefficients (e.g. 1000 x̄³ → 64000 q³) and was
    # measured to make Clarabel return wrong "optimal" answers.
    sf = 1.0
    ev_default = 0.01 / max(1.0, rmax)
    try:
        pf = piecewise_field(problem, law, scale=sf)
    except ValueError as exc:
        return _fail(law, "failed", f"no piecewise-rational form: {exc}", t0)
    eps_v = ev_default if eps_v is None else float(eps_v)
    solves: list[dict[str, Any]] = []
    try:
        sdp = _AnnulusSDP(pf, degree, rin / sf, eps_v)
    except Exception as exc:  # noqa: BLE001
        return _fail(law, "solver_error", f"could not build the SOS program: {exc}", t0)
    setup_s = time.perf_counter() - t0

    def attempt(rho: float) -> tuple[bool, SolveRecord]:
        rec = sdp.solve(rho / sf)
        d = rec.to_dict()
        d["rho_out"] = rho
        solves.append(d)
        ok = (rec.status in ("optimal", "optimal_inaccurate") and rec.objective is not None
              and rec.objective > m_tol)
        return ok, rec

    lo, hi = rmin, rmax
    ok_hi, rec = attempt(hi)
    warm = None
    if ok_hi:
        best = (hi, rec.objective)
    else:
        if warm_start and degree >= 6:
            c4 = sos_lyapunov(problem, law, degree=4, rho_in=rin, rho_max=rmax, rho_min=rmin,
                              bisection_steps=bisection_steps, eps_v=eps_v, backoffs=backoffs[:1],
                              warm_start=False)
            warm = {"degree4_status": c4.status, "degree4_rho_out": c4.data.get("rho_out")}
            if c4.data.get("rho_out") is not None and c4.status in ("optimal", "optimal_inaccurate"):
                lo = float(c4.data["rho_out"])
        ok_lo, rec = attempt(lo)
        if not ok_lo:
            return _fail(law, "infeasible",
                         f"no degree-{degree} V decreases on the annulus ρ ∈ [{rin:.3g}, {lo:.3g}] "
                         f"(last solve: {rec.status}, m = {rec.objective})", t0, solves=solves,
                         degree=degree, rho_in=rin, warm_start=warm)
        best = (lo, rec.objective)
        for _ in range(bisection_steps):
            mid = 0.5 * (lo + hi)
            ok, rec = attempt(mid)
            if ok:
                lo, best = mid, (mid, rec.objective)
            else:
                hi = mid
    rho_out, m_opt = best
    last: SOSLyapunovCertificate | None = None
    shrink_log: list[float] = []
    for attempt_no in range(1 + shrink_steps):
        if attempt_no > 0:
            # the certificate at this radius did not verify exactly (ill-conditioned Gram terms at
            # large radii): retry at a smaller outer radius
            rho_try = rin + shrink * (rho_out - rin)
            if rho_try <= rmin * (1 - 1e-9) and rho_try < rho_out:
                rho_try = rmin
            if rho_try >= rho_out:
                break
            ok, rec = attempt(rho_try)
            if not ok:
                break
            rho_out, m_opt = rho_try, rec.objective
            shrink_log.append(rho_out)
        sdp.rho2.value = (rho_out / sf) ** 2
        for bo in backoffs:
            cert = _certificate_at(problem, law, sdp, pf, degree, rin, rho_out, m_opt, bo, eps_v, solves, t0)
            cert.data.update(setup_s=setup_s, warm_start=warm, shrunk_to=shrink_log,
                             bisection={"rho_min": rmin, "rho_max": rmax, "steps": bisection_steps})
            if cert.status in ("solver_error", "failed"):
                last = cert
                continue
            v = cert.verify()
            cert.data["verdict"] = v
            if v.verified:
                object.__setattr__(cert, "solve_time_s", time.perf_counter() - t0)
                if shrink_log:
                    object.__setattr__(cert, "message", cert.message + " (outer radius reduced until the "
                                       "exact verification passed)")
                return cert
            last = cert
            object.__setattr__(cert, "message",
                               cert.message + f" — not verified at back-off {bo}: {v.message}")
    assert last is not None
    object.__setattr__(last, "status", "not_verified" if last.status.startswith("optimal") else last.status)
    object.__setattr__(last, "solve_time_s", time.perf_counter() - t0)
    return last


def _certificate_at(problem: Problem, law: FeedbackLaw, sdp: _AnnulusSDP, pf: PiecewisePolyField,
                    degree: int, rin: float, rho_out: float, m_opt: float, backoff: float, eps_v: float,
                    solves: list[dict[str, Any]], t0: float) -> SOSLyapunovCertificate:
    """Back off m to ``backoff``·m_opt, take the interior point, compute the levels, build the object."""
    rec_b = sdp.backoff(backoff * m_opt)
    sb = rec_b.to_dict()
    sb.update(rho_out=rho_out, backoff=backoff)
    solves.append(sb)
    if rec_b.status not in ("optimal", "optimal_inaccurate"):
        return _fail(law, "solver_error", f"back-off solve failed: {rec_b.status} {rec_b.message}", t0,
                     solves=solves, degree=degree)
    return assemble_certificate(law, pf, sdp.basis_V, sdp.P.bases, sdp.plan, sdp.grams(), sdp.scalars(),
                                degree, rin, rho_out, backoff * m_opt, backoff, eps_v, solves, t0)


def assemble_certificate(law: FeedbackLaw, pf: PiecewisePolyField, basis_V: list[Mono],
                         bases: dict[str, list[Mono]], plan: dict[str, Any], grams: dict[str, np.ndarray],
                         scal: dict[str, float], degree: int, rin: float, rho_out: float, m_target: float,
                         backoff: float, eps_v: float, solves: list[dict[str, Any]],
                         t0: float) -> SOSLyapunovCertificate:
    """Build the certificate from numerical Gram matrices of the annulus program (any solver).

    ``grams`` maps the block names of :class:`_AnnulusSDP` to their values on the bases
    ``bases``; the levels are computed here (two small cvxpy programs) and everything is
    rounded for the exact verification.  Used by :func:`sos_lyapunov` and by the benchmark to
    re-verify the peers' solutions with the same verifier.
    """
    sf = float(pf.scale)
    QV = _round_gram(grams["Q_V"])
    m_exact = _dyadic(min(scal.get("m", m_target), m_target) * (1 - 1e-9))
    ev = _dyadic(eps_v)
    V = qpoly_add(qpoly_gram(basis_V, QV), {(2, 0): ev, (0, 2): ev})
    rin_q = to_qq(rin / sf, max_den=10**9)
    rout_q = to_qq(rho_out / sf, max_den=10**9)
    cplus, lev_o, rec_o = _level_sdp(basis_V, V, qq_to_float(rout_q), outer=True)
    cminus, lev_i, rec_i = _level_sdp(basis_V, V, qq_to_float(rin_q), outer=False)
    for nm, rr in (("level_out", rec_o), ("level_in", rec_i)):
        dd = rr.to_dict()
        dd["program"] = nm
        solves.append(dd)
    if cplus is None or cminus is None:
        return _fail(law, "solver_error", f"level programs failed ({rec_o.status}, {rec_i.status})", t0,
                     solves=solves, degree=degree)
    cplus_q, cminus_q = _dyadic(cplus), _dyadic(cminus)
    c_out_q, c_in_q = _dyadic(cplus * 0.999), _dyadic(cminus * 1.001 + 1e-12)
    deltas = {}
    for j, entry in enumerate(plan["regions"]):
        if entry["den"] is not None:
            deltas[j] = _dyadic(scal[entry["den"]["delta"]] * (1 - 1e-6))
    xt, yt = sp.symbols("xt yt", real=True)
    cx, cy = (sp.nsimplify(c, rational=True) for c in pf.center)
    S = pf.scale
    V_sym = sp.expand(qpoly_to_sympy(V, ((xt - cx) / S, (yt - cy) / S)))
    status = "optimal" if all(x["status"] == "optimal" for x in solves[-3:]) else "optimal_inaccurate"
    G = 1.0 / sf * (1 + 1e-12)
    mf = qq_to_float(m_exact)
    data = {
        "field": pf, "V_gram": (basis_V, QV), "eps_v": ev, "m_exact": m_exact,
        "rho_in": rin, "rho_out": rho_out, "rho_in_q": rin_q, "rho_out_q": rout_q, "scale": str(S),
        "grams": {n: (bases[n], grams[n]) for n in grams}, "plan": plan, "deltas": deltas,
        "G_exact": QQ(1), "c_out_exact": c_out_q, "c_in_exact": c_in_q, "c_out_plus_exact": cplus_q,
        "c_in_minus_exact": cminus_q, "level_grams": {"outer": lev_o, "inner": lev_i},
        "degree": degree, "solves": solves, "backoff": backoff,
        "regions": [reg.description for reg in pf.regions], "ratio_m_over_G": mf / G,
    }
    if not qq_to_float(c_in_q) < qq_to_float(c_out_q):
        status = "failed"
    return SOSLyapunovCertificate(
        V=V_sym, levels=(qq_to_float(c_in_q), qq_to_float(c_out_q)), m=mf, G=G, status=status,
        message=(f"degree {degree}: L_f V ≤ −{mf:.4g} on {{{qq_to_float(c_in_q):.4g} ≤ V ≤ "
                 f"{qq_to_float(c_out_q):.4g}}} ⊂ {{{rin:.3g} ≤ ρ ≤ {rho_out:.3g}}}; "
                 f"|∂V/∂x̃| ≤ {G:.4g} there"),
        method="SOS on cvxpy (Gram matrices, S-procedure on the ρ-annulus and the law's regions; "
               "Clarabel, SCS fallback), exact rational re-verification",
        solve_time_s=time.perf_counter() - t0, law_name=law.name, data=data,
    )


# ---------------------------------------------------------------------------------------------
# Dispatch (SOS for piecewise-rational laws, interval cells otherwise) and the report section
# ---------------------------------------------------------------------------------------------


class NotBuiltCertificate(LyapunovCertificate):
    """Placeholder result when no certificate engine applies to the law (status "not built")."""

    def verify(self) -> Verdict:
        return Verdict(False, None, "none", self.message)


def certify_lyapunov(problem: Problem, law: FeedbackLaw, *, degree: int = 6, quick: bool = False,
                     **kw: Any) -> LyapunovCertificate:
    """A strict Lyapunov certificate on an annulus for (9), by the engine that fits the law.

    Piecewise-rational sympy view → :func:`sos_lyapunov` (degree ``degree``; ``quick`` uses 4);
    otherwise ``designkit.certificates.cells.certify_lyapunov_cells`` (interval cells) when that
    engine is installed; otherwise a result with status "not built".  Never raises.
    """
    import importlib
    import importlib.util

    t0 = time.perf_counter()
    try:
        if has_piecewise_rational_view(law):
            return sos_lyapunov(problem, law, degree=4 if quick else degree, **kw)
        if importlib.util.find_spec("designkit.certificates.cells") is not None:
            cells = importlib.import_module("designkit.certificates.cells")
            fn = getattr(cells, "certify_lyapunov_cells", None)
            if fn is not None:
                return fn(problem, law)
        xt = sp.Symbol("xt", real=True)
        return NotBuiltCertificate(V=sp.Integer(0) * xt, levels=(math.nan, math.nan), m=math.nan,
                                   G=math.nan, status="not built",
                                   message=f"law {law.name!r} has no piecewise-rational view and the cell "
                                           "engine (designkit.certificates.cells) is not installed",
                                   method="none", solve_time_s=time.perf_counter() - t0,
                                   law_name=law.name)
    except Exception as exc:  # noqa: BLE001
        return _fail(law, "failed", f"{type(exc).__name__}: {exc}", t0)


def lyapunov_summary(cert: LyapunovCertificate) -> dict[str, Any]:
    """The CLI/report keys: V, levels, m, G, status, solve_time_s, verified (+ details)."""
    v = cert.data.get("verdict") if isinstance(cert.data.get("verdict"), Verdict) else cert.verify()
    out = {
        "V": str(cert.V), "levels": [float(x) for x in cert.levels], "m": cert.m, "G": cert.G,
        "status": cert.status, "solve_time_s": cert.solve_time_s, "verified": bool(v.verified),
        "law": cert.law_name, "method": cert.method, "message": cert.message,
        "verification": v.to_dict(),
    }
    d = cert.data
    for k in ("degree", "rho_in", "rho_out", "regions", "backoff", "warm_start"):
        if k in d:
            out[k] = d[k]
    if "solves" in d:
        out["solves"] = d["solves"]
        out["fallbacks"] = sum(1 for s in d["solves"] if s.get("fallback"))
    return out


LYAPUNOV_STATEMENT = ("For the law's feedback system (9) there are V and levels c_in < c_out with "
                      "L_f V ≤ −m < 0 on the annulus {c_in ≤ V ≤ c_out} and |∂V/∂x̃| ≤ G there "
                      "(the m and G of Section 3.3).")
