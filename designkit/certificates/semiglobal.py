"""Theorem 2 made constructive: a certified α₀ for a given bounded set B (Section 3.3).

Setting (paper's notation).  Along (8) the estimate w = Π(ẑ) = (ẑ₂, ẑ₃) obeys
ẇ = f(w) − (2ε₁, 0) with f the closed loop (9), and ε obeys ε̇ = (A + uB − KC)ε with
½ d‖ε‖²/dt = −αε₁² (10), so ‖ε(t)‖ ≤ ‖ε(0)‖ and, from ε̇₁ = −αε₁ + 2ε₂ (Lemma 1),

    |ε₁(t)| ≤ e^{−αt}|ε₁(0)| + 2‖ε(0)‖(1 − e^{−αt})/α.

Given a strict Lyapunov certificate of (9) on the annulus D_{k+1} \\ D_k (m = inf −L_f V > 0,
G = sup |∂V/∂x̃|, from :mod:`designkit.certificates.cells`) and ψ ≥ ‖ε(0)‖, this module computes
rigorously

* R ≥ sup ‖(u ỹ + 1 − 2ε₁, −u x̃)‖ over D_{k+1} × {|ε₁| ≤ ψ} (interval cells covering D_{k+1});
* dist(D_k, ∁D_{k+1}) ≥ (c_out − c_in)/sup_{annulus} |∇V| (a segment from D_k to ∂D_{k+1} has a
  sub-segment inside the annulus along which V rises by c_out − c_in);
* τ = dist/(R + 1): Π(ẑ(t)) ∈ D_{k+1} for t ∈ [0, τ] whatever α;
* α₀: the smallest α such that 2G·sup_{t>τ} b_α(t) ≤ m, where b_α is the right side above with
  |ε₁(0)|, ‖ε(0)‖ ≤ ψ.  sup_{t>τ} b_α(t)/ψ = e^{−ατ}(1 − 2/α) + 2/α for α > 2 (decreasing in t),
  and 2/α for α ≤ 2 (increasing, not attained); the map α ↦ sup is strictly decreasing, so the
  condition holds exactly for α > α₀.

What α₀ guarantees (proved here, given the certified numbers): for every α > α₀, every solution
of (7) with z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k and ‖ẑ(0) − z(0)‖ ≤ ψ has Π(ẑ(t)) ∈ D_{k+1} and
‖ε(t)‖ ≤ ψ for all t ≥ 0 — it is bounded (Section 3.3).  Convergence to P* then follows from
Section 3.2 (a bounded solution has ε₁ → 0 and its ω-limit set contains the target orbit; the
pair (C, A + u_max B − KC) is observable — checked here — so ε → 0 there) and Section 3.1 (local
asymptotic stability, :mod:`designkit.certificates.local`), with GAS of (9) for the law as
hypothesis (the law's own structural certificate).  The neighbourhood of the target is never
part of the annulus: it is handled by 3.1–3.2, not by α₀.

Note on Section 3.2 of the paper: it writes that Ω contains a trajectory with ẑ ≡ (0, r) and
uses observability at u = −u_max; for the counter-clockwise target (0, −r) the input there is
u_max, so the observability needed is at +u_max (both signs are checked here).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.base import LyapunovCertificate, Verdict, exact_gain
from designkit.certificates.cells import (
    CLASS_ANNULUS,
    CLASS_OUTSIDE,
    CellLyapunovCertificate,
    certify_lyapunov_cells,
)
from designkit.certificates.feedback_field import XT, YT, feedback_field
from designkit.certificates.intervals import Interval, compile_interval
from designkit.certificates.lemma1 import alpha_threshold, lemma1_bound
from designkit.certificates.lemma1 import lemma1_bound_iv as _lemma1_bound_iv  # the name report_data uses
from designkit.certificates.local import local_stability
from designkit.certificates.strict_search import certify_strict_lyapunov
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.recommended import recommended_law
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.systems import Problem

__all__ = [
    "lemma1_bound",
    "alpha_threshold",
    "error_structure",
    "SemiGlobalCertificate",
    "semiglobal_certificate",
    "default_law",
]


# ---------------------------------------------------------------------------------------------
# The parts of Sections 3.1–3.2 the conclusion needs
# ---------------------------------------------------------------------------------------------


def error_structure(problem: Problem, observer: ConstantGainObserver | None = None) -> dict[str, Any]:
    """Identity (10), the ε₁-equation constants and observability at ±u_max, exactly (sympy).

    * sym(A + uB − KC) = −α C'C for u = ±u_max (affine in u, so on the whole segment): (10).
    * Row 1 of M(u) = A + uB − KC is (−α, c) with c independent of α: ε̇₁ = −αε₁ + c·ε_{2:},
      c₁ = max_{u=±u_max} ‖c‖ (drone: 2).
    * det of the observability matrix of (C, M(u)) as a polynomial in (α, u), and its value at
      u = ±u_max: nonzero for every α > 0 means observable (Sections 3.1, 3.2).

    Parameters
    ----------
    problem : Problem
        The problem (its system (5)).
    observer : ConstantGainObserver, optional
        The gain family K(α) = K₀ + αK₁; default the paper's, K = (αI + A')C'.

    Returns
    -------
    dict
        ``identity_10``, ``row1_diag_is_minus_alpha``, ``row1_offdiag_alpha_free`` (bools), ``c1``,
        ``observability_det`` and per bound u = ±u_max ``observability`` (the determinant and
        whether it is nonzero for every α > 0), ``method``.
    """
    s = problem.system
    n = s.n
    al, u = sp.symbols("alpha u", real=True)
    A = sp.Matrix(s.A).applyfunc(sp.nsimplify)
    B = sp.Matrix(s.B).applyfunc(sp.nsimplify)
    C = sp.Matrix(s.C).applyfunc(sp.nsimplify)
    K = exact_gain(ConstantGainObserver.paper(s) if observer is None else observer, al)
    M = A + u * B - K * C
    sym = sp.simplify((M + M.T) / 2 + al * C.T * C)
    identity_10 = all(sp.simplify(sym.subs(u, v)) == sp.zeros(n, n) for v in (s.u_min, s.u_max))
    row = M[0, :]
    diag_ok = sp.simplify(row[0] + al) == 0
    off = row[1:]
    off_alpha_free = all(sp.diff(e, al) == 0 for e in off)
    c1 = max(float(sp.sqrt(sum(sp.nsimplify(e.subs(u, v))**2 for e in off))) for v in (s.u_min, s.u_max))
    O = sp.Matrix.vstack(*[C * M**k for k in range(n)])
    det = sp.factor(sp.expand(O.det()))
    obs = {}
    for v in (s.u_min, s.u_max):
        d = sp.factor(det.subs(u, sp.nsimplify(v)))
        # nonzero for all α > 0: no positive root
        roots = [r_ for r_ in sp.Poly(d, al).all_roots() if r_.is_real and r_ > 0] if d.has(al) else []
        obs[f"{v:g}"] = {"det": str(d), "observable_for_all_alpha_gt_0": bool(d != 0 and not roots)}
    return {"identity_10": bool(identity_10), "row1_diag_is_minus_alpha": bool(diag_ok),
            "row1_offdiag_alpha_free": bool(off_alpha_free), "c1": c1,
            "observability_det": str(det), "observability": obs,
            "method": "exact sympy arithmetic on the matrices of (5) and K = (αI + A')C'"}


# ---------------------------------------------------------------------------------------------
# The certificate
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SemiGlobalCertificate:
    """The Section 3.3 chain for (problem, law, B): R, dist, τ, m, G → α₀, with ``verify()``.

    B = {(ẑ(0), z(0)) : z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k, ‖ẑ(0) − z(0)‖ ≤ ψ} with D_k = {V ≤ c_in}
    (it contains the disc x̄² + ȳ² ≤ ``level`` when V is the constructed W).

    Attributes
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law.
    lyapunov : CellLyapunovCertificate
        The annulus certificate (m, G).
    psi : float
        ψ.
    level : float or None
        The disc level c (constructed W).
    levels : (float, float)
        (c_in, c_out).
    R : float
        Bound of the field of (8) on D_{k+1} × {|ε₁| ≤ ψ}.
    dist : float
        Lower bound of dist(D_k, ∁D_{k+1}).
    tau : float
        τ = dist/(R + 1).
    m : float
        inf −L_f V.
    G : float
        sup |∂V/∂x̃|.
    k1 : float
        Injection gain k₁.
    c1 : float
        Lemma 1's c₁.
    alpha_0 : float
        The certified threshold α₀.
    status : str
        ``ok`` or ``failed``.
    message : str
        Why it failed.
    ingredients : dict
        Every number with method and tolerance.
    checks : dict
        Exact structure checks and Section 3.1.
    solve_time_s : float
        Wall time.
    R_cell : int
        Index of the cell realizing R.
    """

    problem: Problem
    law: FeedbackLaw
    lyapunov: CellLyapunovCertificate
    psi: float
    level: float | None
    levels: tuple[float, float]
    R: float
    dist: float
    tau: float
    m: float
    G: float
    k1: float
    c1: float
    alpha_0: float
    status: str
    message: str
    ingredients: dict[str, Any] = field(default_factory=dict)
    checks: dict[str, Any] = field(default_factory=dict)
    solve_time_s: float = 0.0
    R_cell: int = -1

    @property
    def guarantee(self) -> str:
        c_in, c_out = self.levels
        return (f"for every α > α₀ = {self.alpha_0:.6g}: every solution of (7) with z(0) ∈ 𝒵, "
                f"Π(ẑ(0)) ∈ D_k = {{V ≤ {c_in:.6g}}} and ‖ẑ(0) − z(0)‖ ≤ ψ = {self.psi:g} keeps "
                f"Π(ẑ(t)) ∈ D_{{k+1}} = {{V ≤ {c_out:.6g}}} and ‖ε(t)‖ ≤ ψ for all t ≥ 0 (bounded, "
                "Section 3.3); it then converges to P* by Sections 3.2 and 3.1 (GAS of (9) for the "
                "law, observability at u_max, local asymptotic stability)")

    def verify(self, full: bool = False) -> Verdict:
        """Independent re-check of the chain.

        (a) the Lyapunov certificate's own ``verify()`` (exact tiling + mpmath.iv on its cells),
            and the chain's m ≤ its certified m, G ≥ its certified G;
        (b) R on the 32 cells of D_{k+1} with the largest numpy bound and 32 random ones,
            re-evaluated with ``mpmath.iv`` (all cells with ``full=True``), must not exceed R;
        (c) dist, τ and the inequality k₁Gψ·sup_{t>τ} b_α(t)/ψ ≤ m at α = α₀ re-evaluated in
            ``mpmath.iv`` arithmetic (exp enclosed by mpmath's interval exp).

        Margin: (m − k₁Gψ·bound(α₀))/m (≥ 0 when the chain holds; ≈ 1e−9 by construction of α₀).

        Parameters
        ----------
        full : bool, optional
            Re-check every cell (of the Lyapunov certificate and of R) instead of a sample.

        Returns
        -------
        Verdict
            The chain's verdict; an error during the check is a failed verdict.
        """
        method = "Lyapunov cell verify + mpmath.iv re-evaluation of R, dist, τ and the α₀ inequality"
        if self.status != "ok":
            return Verdict(False, None, method, f"certificate status {self.status}: {self.message}")
        try:
            from mpmath import iv, mpf

            # the chain's own m, G, k₁, c₁ are not believed: m, G must be what the Lyapunov
            # certificate proves, k₁ = 2 is (8)'s, c₁ is recomputed from the problem
            lm, lg = self.lyapunov.m, self.lyapunov.G
            if not (math.isfinite(self.m) and self.m <= lm * (1 + 1e-12)):
                return Verdict(False, -1.0, method,
                               f"m = {self.m} exceeds the Lyapunov certificate's m = {lm}")
            if not (math.isfinite(self.G) and self.G >= lg * (1 - 1e-12)):
                return Verdict(False, -1.0, method,
                               f"G = {self.G} is below the Lyapunov certificate's G = {lg}")
            if self.k1 != 2.0:
                return Verdict(False, -1.0, method, f"k₁ = {self.k1}, but (8) gives k₁ = 2")
            c1 = float(error_structure(self.problem)["c1"])
            if not math.isclose(self.c1, c1, rel_tol=1e-12, abs_tol=1e-15):
                return Verdict(False, -1.0, method, f"c₁ = {self.c1}, but the problem gives c₁ = {c1}")
            if tuple(self.levels) != tuple(self.lyapunov.levels):
                return Verdict(False, -1.0, method, "the chain's levels are not the Lyapunov certificate's")
            vl = self.lyapunov.verify(full=full)
            if not vl.verified:
                return Verdict(False, vl.margin, method, f"Lyapunov certificate: {vl.message}",
                               {"lyapunov": vl.to_dict()})
            Rchk = _R_mp_check(self, full=full)
            if not Rchk["ok"]:
                return Verdict(False, -1.0, method, Rchk["message"], {"R": Rchk})
            iv.prec = 53
            c_in, c_out = self.levels
            dist_iv = (iv.mpf(c_out) - iv.mpf(c_in)) / iv.mpf(self.lyapunov.grad_sup)
            if not mpf(self.dist) <= mpf(dist_iv.a):
                return Verdict(False, -1.0, method, f"dist {self.dist} exceeds its recomputation {dist_iv}")
            tau_iv = iv.mpf(self.dist) / (iv.mpf(self.R) + 1)
            if not mpf(self.tau) <= mpf(tau_iv.a):
                return Verdict(False, -1.0, method, f"tau {self.tau} exceeds its recomputation {tau_iv}")
            lhs = iv.mpf(self.k1) * iv.mpf(self.G) * iv.mpf(self.psi) * _lemma1_bound_iv(
                self.alpha_0, self.tau, self.c1)
            hi = mpf(lhs.b)
            margin = float((mpf(self.m) - hi) / mpf(self.m))
            ok = hi <= mpf(self.m)
            det = {"lyapunov": vl.to_dict(), "R": Rchk, "alpha_inequality_lhs_sup": float(hi),
                   "m": self.m}
            return Verdict(bool(ok), margin, method,
                           "chain verified" if ok else "k1 G psi bound(alpha_0) exceeds m", det)
        except Exception as exc:  # noqa: BLE001 - reported
            return Verdict(False, None, method, f"verification error: {type(exc).__name__}: {exc}")

    def to_dict(self, verdict: Verdict | None = None) -> dict[str, Any]:
        """JSON-ready description of the chain and its verification.

        Parameters
        ----------
        verdict : Verdict, optional
            A verdict already computed (default: :meth:`verify` runs now).

        Returns
        -------
        dict
            α₀ and every ingredient, the guarantee, the checks and the verification.
        """
        v = self.verify() if verdict is None else verdict
        return {
            "alpha_0": self.alpha_0, "R": self.R, "tau": self.tau, "dist": self.dist, "m": self.m,
            "G": self.G, "levels": list(self.levels), "level": self.level, "psi": self.psi,
            "k1": self.k1, "c1": self.c1, "V": str(self.lyapunov.V), "law": self.law.name,
            "status": self.status, "message": self.message, "guarantee": self.guarantee,
            "ingredients": self.ingredients, "checks": self.checks,
            "lyapunov": {k: val for k, val in self.lyapunov.summary().items() if k != "grid"},
            "verified": v.verified, "verification": v.to_dict(), "solve_time_s": self.solve_time_s,
        }


def _R_cells(cert: CellLyapunovCertificate, psi: float, k: tuple[float, float]) -> tuple[np.ndarray, int]:
    """Upper bounds of ‖f(w, u) − k ε₁‖ per cell of D_{c_out}, |ε₁| ≤ ψ (numpy intervals)."""
    ff = feedback_field(cert.problem)
    mask = cert.classes != CLASS_OUTSIDE
    idx = np.flatnonzero(mask)
    xlo, xhi, ylo, yhi = cert.leaf_boxes(mask)
    X, Y = Interval(xlo, xhi), Interval(ylo, yhi)
    ulo, uhi = cert.law.interval(xlo, xhi, ylo, yhi)
    U = Interval(np.asarray(ulo, float), np.asarray(uhi, float))
    fn = compile_interval(list(ff.f0) + list(ff.f1), [XT, YT])
    f0x, f0y, f1x, f1y = fn(X, Y)
    F1 = f0x + U * f1x
    F2 = f0y + U * f1y
    P = Interval.point(np.full(len(idx), float(psi)))
    a1 = F1.abs() + Interval.point(abs(k[0])) * P
    a2 = F2.abs() + Interval.point(abs(k[1])) * P
    Rb = (a1.sqr() + a2.sqr()).sqrt().hi
    return Rb, idx


def _R_mp_check(sg: SemiGlobalCertificate, full: bool = False, n: int = 32) -> dict[str, Any]:
    from mpmath import iv, mpf

    cert = sg.lyapunov
    ff = feedback_field(sg.problem)
    Rb, idx = _R_cells(cert, sg.psi, (sg.k1, 0.0))
    if full:
        pick = np.arange(len(idx))
    else:
        rng = np.random.default_rng(1)
        pick = np.unique(np.concatenate([np.argsort(Rb)[::-1][:n],
                                         rng.choice(len(idx), size=min(n, len(idx)), replace=False)]))
    xlo, xhi, ylo, yhi = cert.leaf_boxes(idx[pick])
    ulo, uhi = cert.law.interval(xlo, xhi, ylo, yhi)
    fs = [sp.lambdify([XT, YT], e, modules=[{"sqrt": iv.sqrt}, "mpmath"]) for e in (*ff.f0, *ff.f1)]
    iv.prec = 53
    worst = -math.inf
    for j in range(len(pick)):
        X = iv.mpf([xlo[j], xhi[j]])
        Y = iv.mpf([ylo[j], yhi[j]])
        U = iv.mpf([ulo[j], uhi[j]])
        vals = [iv.mpf(0) + f(X, Y) for f in fs]
        F1 = vals[0] + U * vals[2]
        F2 = vals[1] + U * vals[3]
        m1 = max(abs(mpf(F1.a)), abs(mpf(F1.b))) + abs(sg.k1) * mpf(sg.psi)
        m2 = max(abs(mpf(F2.a)), abs(mpf(F2.b)))
        Rj = iv.sqrt(iv.mpf(m1) ** 2 + iv.mpf(m2) ** 2)
        worst = max(worst, float(mpf(Rj.b)))
    ok = worst <= sg.R
    return {"ok": bool(ok), "checked_cells": int(len(pick)), "max_recomputed": worst, "R": sg.R,
            "message": "" if ok else f"mpmath R bound {worst} exceeds stored R {sg.R}"}


def default_law(problem: Problem) -> FeedbackLaw:
    """The law the semi-global certificate uses by default: designkit's recommended law.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    FeedbackLaw
        :func:`designkit.feedback.recommended_law` of ``problem``.

    Raises
    ------
    ValueError
        If the recommended law cannot be built for ``problem`` (no silent switch to another law).
    """
    return recommended_law(problem)


def semiglobal_certificate(
    problem: Problem,
    law: FeedbackLaw,
    *,
    psi: float,
    level: float | None = None,
    certificate: LyapunovCertificate | None = None,
    outer_level: float | None = None,
    outer_ratio: float | None = None,
    quick: bool = False,
    family: str = "auto",
) -> SemiGlobalCertificate:
    """Compute α₀ of Theorem 2 for B = {Π(ẑ(0)) ∈ D_k, ‖ε(0)‖ ≤ ψ} (module docstring).

    Either ``level`` = c (the constructed strict W is used: D_k ⊇ {x̄² + ȳ² ≤ c}, D_{k+1} from
    ``outer_level`` (W units), ``outer_ratio`` = c_out/c_in, or the ratio optimized for α₀), or a
    ``certificate`` (any LyapunovCertificate: its V and levels are re-certified by cells unless it
    is already a cell certificate).  ``family`` selects the strict construction ("auto", "beta",
    "harmonic"; see :func:`certify_strict_lyapunov`).  Bad arguments raise ValueError naming
    them; numerical failure
    gives ``status="failed"`` with the reason.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    psi : float
        ψ > 0: ‖ẑ(0) − z(0)‖ ≤ ψ in B.
    level : float, optional
        c: the disc {x̄² + ȳ² ≤ c} inside D_k (constructed W).
    certificate : LyapunovCertificate, optional
        A given Lyapunov certificate instead of the constructed W.
    outer_level : float, optional
        c_out in W units.
    outer_ratio : float, optional
        q = c_out/c_in.
    quick : bool, optional
        Coarser construction, and the local-stability check skipped.
    family : {"auto", "beta", "harmonic"}, optional
        The strict construction.

    Returns
    -------
    SemiGlobalCertificate
        Status ``"ok"`` with α₀ and every ingredient, or ``"failed"`` with the reason.

    Raises
    ------
    ValueError
        If ``psi``, ``law``, ``level``/``certificate`` or the problem's injection is invalid.
    """
    t0 = time.perf_counter()
    try:
        p = float(psi)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"psi must be a positive number; got psi={psi!r}") from exc
    if not (math.isfinite(p) and p > 0):
        raise ValueError(f"psi must be a positive number; got psi={psi!r}")
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a FeedbackLaw; got {type(law).__name__}")
    ff = feedback_field(problem)
    if ff.inj[1] != 0:
        raise ValueError(f"problem {problem.name!r}: the injection (K)_idx = {ff.inj} has a second "
                         "component; the bound is implemented for injection along x̃ as in (8)")
    k1 = abs(ff.inj[0])
    es = error_structure(problem)
    c1 = float(es["c1"])
    if certificate is None:
        if level is None:
            raise ValueError("give level (the disc x̄² + ȳ² ≤ level inside D_k) or a certificate")
        cert = certify_strict_lyapunov(problem, law, level, p, outer_level=outer_level,
                                       outer_ratio=outer_ratio, quick=quick, family=family)
    elif isinstance(certificate, CellLyapunovCertificate):
        cert = certificate
    elif isinstance(certificate, LyapunovCertificate):
        cert = certify_lyapunov_cells(problem, law, certificate.V, certificate.levels)
    else:
        raise ValueError(f"certificate must be a LyapunovCertificate; got {type(certificate).__name__}")
    checks: dict[str, Any] = {"error_structure": es}
    try:
        if quick:
            raise RuntimeError("skipped in quick mode")
        loc = local_stability(problem, law, alpha=1.0)
        checks["local"] = {"status": loc.status, "conclusion": loc.conclusion,
                           "source": "designkit.certificates.local.local_stability"}
    except Exception as exc:  # noqa: BLE001 - reported
        checks["local"] = {"status": "not available", "message": f"{type(exc).__name__}: {exc}"}

    def _fail(msg: str) -> SemiGlobalCertificate:
        return SemiGlobalCertificate(
            problem=problem, law=law, lyapunov=cert, psi=p, level=level, levels=cert.levels,
            R=math.nan, dist=math.nan, tau=math.nan, m=cert.m, G=cert.G, k1=k1, c1=c1,
            alpha_0=math.inf, status="failed", message=msg, checks=checks,
            solve_time_s=time.perf_counter() - t0)

    if cert.status != "verified_bound" or not cert.m > 0:
        return _fail(f"no strict Lyapunov bound on the annulus ({cert.status}): {cert.message}")
    if cert.leaves is None:
        return _fail("the Lyapunov certificate has no cells")
    Rb, idx = _R_cells(cert, p, (k1, 0.0))
    R = float(np.max(Rb))
    R_cell = int(idx[int(np.argmax(Rb))])
    c_in, c_out = cert.levels
    dist = float(((Interval.point(c_out) - Interval.point(c_in)) / Interval.point(cert.grad_sup)).lo)
    tau = float((Interval.point(dist) / (Interval.point(R) + 1.0)).lo)
    a0 = alpha_threshold(m=cert.m, G=cert.G, psi=p, tau=tau, k1=k1, c1=c1)
    ann = cert.classes == CLASS_ANNULUS
    ingredients = {
        "R": {"value": R, "method": "interval cells covering D_{k+1} (numpy outward rounding), "
                                    "|u ỹ + 1| + 2ψ and |u x̃| enclosed per cell, u by law.interval",
              "tolerance": f"upper bound; cells of side ≤ {cert.grid.get('h0', math.nan):.3g}",
              "cells": int(len(idx))},
        "dist": {"value": dist, "method": "(c_out − c_in)/sup_annulus |∇V|, sup |∇V| by interval cells",
                 "tolerance": "lower bound", "grad_sup": cert.grad_sup},
        "tau": {"value": tau, "method": "dist/(R + 1), rounded down", "tolerance": "lower bound"},
        "m": {"value": cert.m, "method": cert.method, "tolerance":
              f"true inf −L_f V ∈ [{cert.m:.6g}, {cert.m_sampled:.6g}] (sampled min at cell centres)",
              "cells": int(ann.sum())},
        "G": {"value": cert.G, "method": cert.method, "tolerance":
              f"true sup |∂V/∂x̃| ∈ [{cert.G_sampled:.6g}, {cert.G:.6g}]"},
        "alpha_0": {"value": a0, "method": "Brent root of k1 G ψ sup_{t>τ} b_α(t)/ψ = m (closed form "
                                           "when m ≥ k1 G ψ), moved up 1e-9 relative",
                    "tolerance": "upper bound of the exact threshold for the certified m, G, τ"},
    }
    status, msg = "ok", ""
    if not math.isfinite(a0):
        status, msg = "failed", "no finite α₀ (m, G or τ degenerate)"
    elif not (es["identity_10"] and es["row1_diag_is_minus_alpha"] and es["row1_offdiag_alpha_free"]):
        status, msg = "failed", "the error dynamics do not have the structure of (10)/Lemma 1"
    return SemiGlobalCertificate(
        problem=problem, law=law, lyapunov=cert, psi=p, level=level, levels=cert.levels, R=R,
        dist=dist, tau=tau, m=cert.m, G=cert.G, k1=k1, c1=c1, alpha_0=a0, status=status,
        message=msg, ingredients=ingredients, checks=checks, solve_time_s=time.perf_counter() - t0,
        R_cell=R_cell)
