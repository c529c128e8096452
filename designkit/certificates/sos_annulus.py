"""SOS Lyapunov certificates on an annulus for the feedback system (9), piecewise-rational laws.

The law's pieces D_j f_j (exact polynomials in the centred coordinates x̄, ȳ, ρ² = x̄² + ȳ²) come
from :func:`designkit.certificates.piecewise.piecewise_field`.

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
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.base import LyapunovCertificate, Verdict
from designkit.certificates.piecewise import PiecewisePolyField, Region, piecewise_field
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
    qpoly_gram,
    qpoly_mul,
    qpoly_scale,
    qpoly_to_sympy,
    qq_to_float,
    to_qq,
)
from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem

__all__ = ["SOSLyapunovCertificate", "sos_lyapunov", "assemble_certificate", "failed_certificate",
           "qpoly_rescale"]

_ONE: Mono = (0, 0)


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
        def _id_degree(r: Region) -> int:
            dj = degree - 1 + max((sum(m) for p in r.Df for m in p), default=0)
            dj = max(dj, max((sum(m) for m in r.D), default=0))
            return dj + dj % 2

        self.deg_ids = [_id_degree(r) for r in pf.regions]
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
        """Solve the max-m program at the outer radius ``rho_out`` (scaled coordinates).

        Parameters
        ----------
        rho_out : float
            ρ_out.

        Returns
        -------
        SolveRecord
            The solve's status and objective m.
        """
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
    """p(R·q) as a polynomial in q, exactly.

    Parameters
    ----------
    p : QPoly
        The polynomial.
    R : element of QQ
        The factor R.

    Returns
    -------
    QPoly
        p(R q) in q.
    """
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

    Attributes
    ----------
    V : sympy expression
        V in the symbols ``xt``, ``yt``.
    levels : (float, float)
        (c_in, c_out), exact dyadic rationals as floats.
    m : float
        Certified inf −L_f V on the annulus.
    G : float
        Certified sup |∂V/∂x̃| there (1/scale: G is normalized to 1 in the program).
    status : str
        Solver/verification outcome.
    message : str
        What it states, or why it failed.
    method : str
        How it was obtained.
    solve_time_s : float
        Wall time of the whole search.
    law_name : str
        Name of the law.
    data : dict
        The exact ingredients listed above.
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

    def _sos_part(name: str) -> tuple[QPoly, float]:
        basis, Q = d["grams"][name]
        Qq = _round_multiplier(Q)
        c = exact_psd(Qq)
        if not c.psd:
            raise _NotVerified(f"multiplier {name} not PSD after rounding: {c.reason}")
        return qpoly_gram(basis, Qq), c.min_pivot

    def _close(name: str, slack: QPoly) -> float:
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
                s_ann, p1 = _sos_part(entry["s_ann"])
                slack = qpoly_add(slack, qpoly_scale(qpoly_mul(s_ann, qpoly_mul(ring_in, ring_out)), QQ(-1)))
                pivs = [p1]
            else:
                s_in, p1 = _sos_part(entry["s_in"])
                s_out, p2 = _sos_part(entry["s_out"])
                slack = qpoly_add(slack, qpoly_scale(qpoly_mul(s_in, ring_in), QQ(-1)),
                                  qpoly_scale(qpoly_mul(s_out, ring_out), QQ(-1)))
                pivs = [p1, p2]
            for name, g in zip(entry["s_g"], reg.ineqs, strict=True):
                sg, pg = _sos_part(name)
                slack = qpoly_add(slack, qpoly_scale(qpoly_mul(sg, g), QQ(-1)))
                pivs.append(pg)
            pivs.append(_close(entry["s0"], slack))
            checks[f"decrease_{j}"] = True
            if entry["den"] is not None:
                de = entry["den"]
                delta = d["deltas"][j]
                if not delta > 0:
                    raise _NotVerified(f"denominator bound δ_{j} = {delta} is not positive")
                sl = qpoly_add(reg.D, {_ONE: -delta})
                t_out, q1 = _sos_part(de["t_out"])
                sl = qpoly_add(sl, qpoly_scale(qpoly_mul(t_out, ring_out), QQ(-1)))
                for name, g in zip(de["t_g"], reg.ineqs, strict=True):
                    tg, _ = _sos_part(name)
                    sl = qpoly_add(sl, qpoly_scale(qpoly_mul(tg, g), QQ(-1)))
                _close(de["t0"], sl)
                checks[f"denominator_{j}"] = True
            min_piv = min(min_piv, *pivs)
        for sgn, tag in ((QQ(1), "p"), (QQ(-1), "m")):
            G = d["G_exact"]
            sl = qpoly_add({_ONE: G}, qpoly_scale(Vx, -sgn))
            p1, _ = _sos_part(f"pi{tag}_out")
            sl = qpoly_add(sl, qpoly_scale(qpoly_mul(p1, ring_out), QQ(-1)))
            _close(f"pi{tag}_0", sl)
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
    bound = _bind_public(cert, V, m, d)
    if bound:
        return Verdict(False, None, "exact rational SOS re-verification", bound,
                       {"checks": checks, "duration_s": time.perf_counter() - t0})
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


def _bind_public(cert: SOSLyapunovCertificate, V: QPoly, m: Any, d: dict[str, Any]) -> str:
    """"" when the public V, m, G, levels are what the exact identities prove, else the reason.

    The identities are checked in the program's coordinates q = (x − c)/S; the public V is
    V(q(x)) (exactly equal as sympy polynomials), the public m may not exceed the exact m, the
    public G may not be below G_exact/S (∂/∂x̃ = (1/S)∂/∂q), and the public annulus must lie inside
    the proven one.  A V scaled by 2, a flipped sign or widened levels fail here.
    """
    pf: PiecewisePolyField = d["field"]
    xt, yt = sp.symbols("xt yt", real=True)
    cx, cy = (sp.nsimplify(c, rational=True) for c in pf.center)
    S = pf.scale
    V_exact = qpoly_to_sympy(V, ((xt - cx) / S, (yt - cy) / S))
    try:
        V_pub = cert.V if isinstance(cert.V, sp.Basic) else None
    except (TypeError, ValueError):
        V_pub = None
    if V_pub is None or sp.expand(V_pub - V_exact) != 0:
        return "the reported V is not the V of the verified Gram identities"
    tol = 1e-12
    if not (isinstance(cert.m, int | float) and math.isfinite(cert.m)) or cert.m > qq_to_float(m) * (1 + tol):
        return f"the reported m = {cert.m} exceeds the exact m = {qq_to_float(m):.12g}"
    g_exact = qq_to_float(d["G_exact"]) / float(S)
    if not (isinstance(cert.G, int | float) and math.isfinite(cert.G)) or cert.G < g_exact * (1 - tol):
        return f"the reported G = {cert.G} is below the exact bound {g_exact:.12g}"
    try:
        c_in, c_out = (float(v) for v in cert.levels)
    except (TypeError, ValueError):
        return "the reported levels are not two numbers"
    lo, hi = qq_to_float(d["c_in_exact"]), qq_to_float(d["c_out_exact"])
    if not (lo * (1 - tol) <= c_in < c_out <= hi * (1 + tol)):
        return f"the reported levels ({c_in}, {c_out}) are not inside the proven ({lo:.12g}, {hi:.12g})"
    return ""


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


def failed_certificate(law: FeedbackLaw, status: str, msg: str, t0: float, **data: Any
                       ) -> SOSLyapunovCertificate:
    """An :class:`SOSLyapunovCertificate` that records a failure (V = 0, NaN levels, m, G).

    Parameters
    ----------
    law : FeedbackLaw
        The law the certificate was sought for.
    status : str
        The status (``"failed"``, ``"infeasible"``, ``"solver_error"`` …).
    msg : str
        What went wrong.
    t0 : float
        ``time.perf_counter()`` at the start of the attempt (the elapsed time is recorded).
    **data : Any
        Extra entries of ``data`` (solver records, the degree …).

    Returns
    -------
    SOSLyapunovCertificate
        A certificate whose ``verify()`` fails and says why.
    """
    xt, yt = sp.symbols("xt yt", real=True)
    return SOSLyapunovCertificate(V=sp.Integer(0) * xt * yt, levels=(math.nan, math.nan), m=math.nan,
                                  G=math.nan, status=status, message=msg, method="SOS (cvxpy)",
                                  solve_time_s=time.perf_counter() - t0, law_name=law.name, data=data)


_fail = failed_certificate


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

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        A law with a piecewise-rational sympy view.
    degree : int, optional
        The degree of V (2, 4, 6 or 8).
    rho_in : float, optional
        ρ_in (default r/4).
    rho_max : float, optional
        The largest ρ_out tried (default 4r).
    rho_min : float, optional
        The smallest ρ_out tried (default 1.5 ρ_in).
    bisection_steps : int, optional
        Number of bisection steps on ρ_out.
    eps_v : float, optional
        ε_V in V ≥ ε_V ρ².
    backoffs : tuple of float, optional
        The back-off factors of m tried in turn.
    warm_start : bool, optional
        For degree ≥ 6, start the bracket at the degree-4 radius.
    m_tol : float, optional
        An optimal m ≤ m_tol counts as infeasible.
    shrink_steps : int, optional
        How often ρ_out may be reduced after a failed exact verification.
    shrink : float, optional
        The reduction factor of ρ_out − ρ_in.

    Returns
    -------
    SOSLyapunovCertificate
        Verified, or with status ``"failed"``, ``"infeasible"``, ``"solver_error"`` or
        ``"not_verified"`` and the reason.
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

    def _attempt(rho: float) -> tuple[bool, SolveRecord]:
        rec = sdp.solve(rho / sf)
        d = rec.to_dict()
        d["rho_out"] = rho
        solves.append(d)
        ok = (rec.status in ("optimal", "optimal_inaccurate") and rec.objective is not None
              and rec.objective > m_tol)
        return ok, rec

    lo, hi = rmin, rmax
    ok_hi, rec = _attempt(hi)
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
        ok_lo, rec = _attempt(lo)
        if not ok_lo:
            return _fail(law, "infeasible",
                         f"no degree-{degree} V decreases on the annulus ρ ∈ [{rin:.3g}, {lo:.3g}] "
                         f"(last solve: {rec.status}, m = {rec.objective})", t0, solves=solves,
                         degree=degree, rho_in=rin, warm_start=warm)
        best = (lo, rec.objective)
        for _ in range(bisection_steps):
            mid = 0.5 * (lo + hi)
            ok, rec = _attempt(mid)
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
            ok, rec = _attempt(rho_try)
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
                note = (" (outer radius reduced until the exact verification passed)" if shrink_log
                        else "")
                return replace(cert, solve_time_s=time.perf_counter() - t0, message=cert.message + note)
            last = replace(cert, message=cert.message + f" — not verified at back-off {bo}: {v.message}")
    assert last is not None
    return replace(last, status="not_verified" if last.status.startswith("optimal") else last.status,
                   solve_time_s=time.perf_counter() - t0)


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

    Parameters
    ----------
    law : FeedbackLaw
        The law.
    pf : PiecewisePolyField
        Its polynomial pieces.
    basis_V : list of monomials
        The basis of V's Gram matrix.
    bases : dict
        The basis of every Gram block, by name.
    plan : dict
        Which blocks belong to which identity (``_AnnulusSDP.plan``).
    grams : dict of str to ndarray
        The numerical Gram matrices.
    scal : dict of str to float
        The numerical scalars (m, δ_j …).
    degree : int
        The degree of V.
    rin : float
        ρ_in.
    rho_out : float
        ρ_out.
    m_target : float
        The m to certify (the backed-off value).
    backoff : float
        The back-off factor used.
    eps_v : float
        ε_V.
    solves : list of dict
        Solver records (the level programs are appended).
    t0 : float
        ``time.perf_counter()`` at the start.

    Returns
    -------
    SOSLyapunovCertificate
        Not yet verified; ``verify()`` does the exact check.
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


