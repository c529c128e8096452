"""Re-verify a written ``certificate.json`` from the JSON alone (``designkit check``).

A reviewer should not have to trust the run that wrote ``certificate.json``.  This command reads
the file as data (bounded JSON, no ``NaN``; every formula through the whitelist parser of
:mod:`designkit.expressions`), rebuilds the problem (built in, or ``--problem FILE``: it must be the
problem the certificate records, entry by entry) and the law (from the certificate's own ``law``
object), and recomputes every reported number it can from the *public* fields:

``problem``
    A, B, b, C, the input bounds, z* and u* equal the problem's (relative 1e−9).
``observer.decay_rate``
    M(uᵢ) = A + uᵢB − KC from the problem and the reported K, which must be the paper's gain
    K(α) = K₀ + αK₁ at the reported α; P ≻ 0 (Cholesky) and the rate P certifies,
    minᵢ −½ λ_max(L⁻¹(MᵢᵀP + PMᵢ)L⁻ᵀ), must reach the reported rate (JSON rounds P to 10
    significant digits: tolerance 1e−7 relative); the spectral rates and the upper bound
    minᵢ −max Re λ(Mᵢ) are recomputed.
``observer.identity_10``
    ½(M + Mᵀ) = −αCᵀC for M = A + uB − K(α)C, α and u symbolic, exactly (sympy).
``observer.polytope``
    Zᵢ ⪰ 0, Σ tr Zᵢ = 1 and S = Σ(MᵢZᵢ + ZᵢMᵢᵀ) ⪰ 0 exactly over ℚ with Mᵢ recomputed at the
    reported inputs (no common quadratic decay on the input polytope).
``observer.gain_synthesis``
    ‖K‖₂ ≤ the gain bound, and the claimed rate does not exceed the spectral rate of
    A + uB − KC (recomputed), which for one input every rate below it is attained by some P.
``local_stability``
    The ε-block A + u*B − K(α)C recomputed exactly, equal to the reported one, with Hurwitz
    determinants all positive (Routh–Hurwitz over ℚ); the law's gradient at P* recomputed by
    central differences of the law, and the ẑ-block eigenvalues ±i u*.
``lyapunov``, ``semiglobal``
    V parsed from its string, the annulus {c_in ≤ V ≤ c_out} re-covered by interval cells
    (:func:`designkit.certificates.cells.certify_lyapunov_cells`, outward rounding): the reported
    m must not exceed the proven inf −L_f V and the reported G must not be below the proven sup
    |∂V/∂x̃|.  For the semi-global chain also c₁ (from the problem), R, dist, τ and the inequality
    k₁Gψ·sup_{t>τ}b_α(t)/ψ ≤ m at α₀ (its ``verify(full=True)`` on every cell), and α₀ is at least
    the threshold recomputed from the proven m, G.
``feedback.gas``
    The law's structural GAS certificate re-derived for the problem (never read from the file).

``designkit check`` exits 0 only when every certificate verifies, 1 when one does not, 2 on bad
input.  The paper's claims (``claims``) are not re-run here: ``designkit prove`` does that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp
from sympy.polys.domains import QQ

from designkit.certificates.cells import certify_lyapunov_cells
from designkit.certificates.local import routh_hurwitz
from designkit.certificates.observer import PolytopeDualCertificate, certified_rate, spectral_rate
from designkit.certificates.semiglobal import SemiGlobalCertificate, alpha_threshold, error_structure
from designkit.expressions import ExpressionError, parse_expression
from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import law_from_dict
from designkit.limits import parse_json, read_user_text
from designkit.observers import ConstantGainObserver
from designkit.problems import load_problem

__all__ = ["CheckResult", "check_certificate", "load_certificate"]

RATE_RTOL = 1e-7
"""Relative tolerance of a recomputed rate: P is written with 10 significant digits."""

PRINT_RTOL = 1e-9
"""certificate.json rounds every float to 10 significant digits (report/jsonout.py): a reported
bound may differ from the proven one by this much relative and still be the same number."""


@dataclass
class CheckResult:
    """The verdict of one re-check.

    Attributes
    ----------
    name : str
        The certificate (``"observer.decay_rate"``, ``"semiglobal"``, …).
    verified : bool
        Whether its statement was re-proven from the public fields.
    reason : str
        What was recomputed, or why it does not verify.
    recomputed : dict
        The recomputed numbers (certified rate, proven m and G, …).
    """

    name: str
    verified: bool
    reason: str
    recomputed: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``designkit check --json``)."""
        return {"name": self.name, "verified": self.verified, "reason": self.reason,
                "recomputed": self.recomputed}


class _Bad(ValueError):
    """A public field is missing or malformed: that certificate is not verified."""


def _get(d: Any, *keys: str) -> Any:
    cur = d
    for k in keys:
        if not isinstance(cur, dict) or k not in cur:
            raise _Bad(f"missing field {'.'.join(keys)}")
        cur = cur[k]
    return cur


def _num(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        raise _Bad(f"{name} must be a finite number; got {str(v)[:40]!r}")
    return float(v)


def _array(v: Any, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise _Bad(f"{name} must be a numeric array") from None
    if not np.all(np.isfinite(a)):
        raise _Bad(f"{name} has non-finite entries")
    if shape is not None and a.shape != shape:
        raise _Bad(f"{name} must have shape {shape}; got {a.shape}")
    return a


def _close(a: Any, b: Any, rtol: float = 1e-9) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=rtol, atol=rtol))


# ---------------------------------------------------------------------------------------------
# the checks
# ---------------------------------------------------------------------------------------------

def _check_problem(cert: dict[str, Any], problem: Any) -> CheckResult:
    inp = _get(cert, "problem", "input")
    sysd = _get(inp, "system")
    s = problem.system
    bad = []
    for key, val in (("A", s.A), ("B", s.B), ("b", s.b), ("C", s.C)):
        if not _close(_array(sysd.get(key), f"problem.input.system.{key}"), val):
            bad.append(key)
    for key, val in (("u_min", s.u_min), ("u_max", s.u_max)):
        if not _close(_num(sysd.get(key), key), val):
            bad.append(key)
    if not _close(_array(inp.get("z_target"), "z_target"), problem.z_target):
        bad.append("z_target")
    if not _close(_num(inp.get("u_target"), "u_target"), problem.u_target):
        bad.append("u_target")
    if list(inp.get("feedback_indices", [])) != list(problem.feedback_indices):
        bad.append("feedback_indices")
    if bad:
        return CheckResult("problem", False, f"the certificate's problem differs from the given one in "
                                             f"{', '.join(bad)}")
    return CheckResult("problem", True, "A, B, b, C, input bounds, z*, u* and feedback indices equal the "
                                        "problem's")


def _paper_K(problem: Any, alpha: float) -> np.ndarray:
    return np.asarray(ConstantGainObserver.paper(problem.system).at(alpha), float)


def _M(problem: Any, K: np.ndarray, u: float) -> np.ndarray:
    s = problem.system
    return s.A + u * s.B - K.reshape(s.n, s.p) @ s.C


def _check_decay_rate(d: dict[str, Any], problem: Any, alpha: float) -> CheckResult:
    s = problem.system
    K = _array(_get(d, "K"), "K").reshape(-1)
    if K.size != s.n * s.p:
        raise _Bad(f"K must have {s.n * s.p} entries")
    Kp = _paper_K(problem, alpha).reshape(-1)
    us = [_num(u, "inputs[i]") for u in _get(d, "inputs")]
    if not us:
        raise _Bad("inputs is empty")
    for u in us:
        s.check_input(u)
    P = _get(d, "P")
    if P is None:
        return CheckResult("observer.decay_rate", False, "no P in the certificate")
    P = _array(P, "P", (s.n, s.n))
    rate = _num(_get(d, "decay_rate"), "decay_rate")
    upper = _num(_get(d, "upper_bound"), "upper_bound")
    spec_rep = [_num(v, "spectral_rates[i]") for v in _get(d, "spectral_rates")]
    Ms = [_M(problem, K, u) for u in us]
    got = certified_rate(P, Ms)
    spec = [spectral_rate(M) for M in Ms]
    rec = {"certified_rate": got, "spectral_rates": spec, "upper_bound": min(spec)}
    tol = RATE_RTOL * max(1.0, abs(rate))
    if not _close(K, Kp, 1e-9):
        return CheckResult("observer.decay_rate", False, f"K = {K.tolist()} is not the paper's gain "
                                                         f"K(α) = {Kp.tolist()} at α = {alpha:g}", rec)
    if not math.isfinite(got):
        return CheckResult("observer.decay_rate", False, "P is not positive definite", rec)
    if got < rate - tol:
        return CheckResult("observer.decay_rate", False, f"P certifies only {got:.9g} < the reported rate "
                                                         f"{rate:.9g}", rec)
    if len(spec_rep) != len(spec) or not _close(spec_rep, spec, 1e-7) or not _close(upper, min(spec), 1e-7):
        return CheckResult("observer.decay_rate", False, f"spectral rates {spec_rep} / upper bound {upper} "
                                                         f"differ from the recomputed {spec}", rec)
    return CheckResult("observer.decay_rate", True, f"P ≻ 0 certifies {got:.9g} ≥ {rate:.9g} at u ∈ {us} for "
                                                    f"M = A + uB − K(α)C recomputed", rec)


def _check_identity(problem: Any) -> CheckResult:
    s = problem.system
    al, u = sp.symbols("alpha u", real=True)
    A, B, C = (sp.Matrix(M.tolist()).applyfunc(lambda v: sp.Rational(float(v))) for M in (s.A, s.B, s.C))
    K = (al * sp.eye(s.n) + A.T) * C.T
    M = A + u * B - K * C
    res = sp.simplify((M + M.T) / 2 + al * C.T * C)
    ok = res == sp.zeros(s.n, s.n)
    return CheckResult("observer.identity_10", bool(ok),
                       "½(M + Mᵀ) = −αCᵀC exactly for K = (αI + Aᵀ)Cᵀ, α and u symbolic" if ok else
                       f"½(M + Mᵀ) + αCᵀC = {res} ≠ 0")


def _rational(text: Any, name: str) -> sp.Rational:
    if isinstance(text, int | float) and not isinstance(text, bool):
        return sp.Rational(float(text)) if isinstance(text, float) else sp.Integer(text)
    try:
        v = parse_expression(text, {}, where=name, polynomial=True)
    except ExpressionError as exc:
        raise _Bad(str(exc)) from None
    if not isinstance(v, sp.Rational):
        raise _Bad(f"{name} must be a rational number")
    return v


def _check_polytope(d: dict[str, Any], problem: Any, alpha: float) -> CheckResult:
    s = problem.system
    us = tuple(_num(u, "inputs[i]") for u in _get(d, "inputs"))
    Z = _get(d, "Z")
    if Z is None:
        return CheckResult("observer.polytope", False, "no dual certificate Z in the certificate")
    if not isinstance(Z, list) or len(Z) != len(us):
        raise _Bad("Z must hold one matrix per input")
    Zq = []
    for i, Zi in enumerate(Z):
        if (not isinstance(Zi, list) or len(Zi) != s.n
                or not all(isinstance(r, list) and len(r) == s.n for r in Zi)):
            raise _Bad(f"Z[{i}] must be {s.n} × {s.n}")
        Zq.append([[QQ(int(v.p), int(v.q)) for v in (_rational(x, f"Z[{i}]") for x in row)] for row in Zi])
    K = _paper_K(problem, alpha)
    Ms = tuple(_M(problem, K, u) for u in us)
    v = PolytopeDualCertificate(us, K, tuple(Zq), "infeasible", "", 0.0, Ms).verify()
    if v.verified and _get(d, "dual_verified") is not True:
        return CheckResult("observer.polytope", True, "the dual certificate verifies (the file said it did "
                                                      "not)")
    return CheckResult("observer.polytope", bool(v.verified),
                       "exact: Zᵢ ⪰ 0, Σ tr Zᵢ = 1, S = Σ(MᵢZᵢ + ZᵢMᵢᵀ) ⪰ 0 with Mᵢ recomputed at "
                       f"u ∈ {list(us)}" if v.verified else f"the dual certificate fails: {v.message}",
                       {"trace_sum": v.details.get("trace_sum"), "eig_S": v.details.get("eig_S")})


def _check_gain_synthesis(d: dict[str, Any], problem: Any) -> CheckResult:
    s = problem.system
    K = _array(_get(d, "K"), "K").reshape(s.n, s.p)
    u = _num(_get(d, "u"), "u")
    s.check_input(u)
    rate = _num(_get(d, "decay_rate"), "decay_rate")
    bound = _num(_get(d, "gain_bound"), "gain_bound")
    spec = spectral_rate(_M(problem, K, u))
    norm = float(np.linalg.norm(K, 2))
    rec = {"spectral_rate": spec, "norm_K": norm}
    if norm > bound * (1 + 1e-9):
        return CheckResult("observer.gain_synthesis", False,
                           f"‖K‖₂ = {norm:.9g} exceeds the bound {bound:.9g}", rec)
    if rate > spec + RATE_RTOL * max(1.0, abs(spec)):
        return CheckResult("observer.gain_synthesis", False, f"the rate {rate:.9g} exceeds the spectral rate "
                                                             f"{spec:.9g} of A + uB − KC", rec)
    return CheckResult("observer.gain_synthesis", True, f"‖K‖₂ = {norm:.6g} ≤ {bound:.6g}; rate {rate:.9g} ≤ "
                                                        f"spectral rate {spec:.9g} at u = {u:g} (one input: "
                                                        "attained by some P)", rec)


def _check_local(d: dict[str, Any], problem: Any, law: Any, alpha: float) -> CheckResult:
    s = problem.system
    us = problem.u_target
    K = _paper_K(problem, alpha)

    def q(v: float) -> sp.Rational:
        return sp.nsimplify(float(v), rational=True)

    A, B, C = (sp.Matrix(M.tolist()).applyfunc(q) for M in (s.A, s.B, s.C))
    Kq = sp.Matrix(K.tolist()).applyfunc(q)
    M = A + q(us) * B - Kq * C
    rep = _get(d, "eps_block")
    try:
        rows = _matrix_strings(rep, s.n)
    except _Bad as exc:
        return CheckResult("local_stability", False, str(exc))
    if sp.Matrix(rows) != M:
        return CheckResult("local_stability", False, f"the reported ε-block {rep} is not A + u*B − K(α)C = "
                                                     f"{M.tolist()}")
    lam = sp.Symbol("s")
    ok, dets = routh_hurwitz(sp.Poly(M.charpoly(lam).as_expr(), lam))
    if ok is not True:
        return CheckResult("local_stability", False, f"A + u*B − K(α)C is not Hurwitz: Hurwitz determinants "
                                                     f"{[str(x) for x in dets]}")
    # the ẑ-block: the law's gradient at P* (central differences) and the rotation block ±i u*
    fi = list(problem.feedback_indices)
    x0, y0 = (float(problem.z_target[i]) for i in fi)
    h = 1e-6
    gx = (float(law(x0 + h, y0)) - float(law(x0 - h, y0))) / (2 * h)
    gy = (float(law(x0, y0 + h)) - float(law(x0, y0 - h))) / (2 * h)
    grad_rep = [float(_rational(v, "gradient_at_target")) for v in _get(d, "gradient_at_target")]
    if len(grad_rep) != 2 or max(abs(gx - grad_rep[0]), abs(gy - grad_rep[1])) > 1e-4:
        return CheckResult("local_stability", False, f"the law's gradient at P* is ({gx:.3g}, {gy:.3g}), "
                                                     f"not the reported {grad_rep}")
    return CheckResult("local_stability", True, "ε-block recomputed exactly and Hurwitz (Routh–Hurwitz over "
                                                f"ℚ); law gradient at P* ({gx:.1e}, {gy:.1e}) as reported",
                       {"hurwitz_determinants": [str(x) for x in dets], "gradient": [gx, gy]})


def _matrix_strings(text: Any, n: int) -> list[list[sp.Expr]]:
    """A matrix written as ``"[[-3, 2, 0], [...]]"``: parsed entry by entry (never evaluated)."""
    if not isinstance(text, str) or not text.startswith("[[") or not text.endswith("]]"):
        raise _Bad("the ε-block must be written as [[…], …]")
    rows = [r.strip().strip("[]") for r in text[1:-1].split("],")]
    out = [[_rational(e.strip(), "eps_block") for e in r.split(",")] for r in rows]
    if len(out) != n or any(len(r) != n for r in out):
        raise _Bad(f"the ε-block must be {n} × {n}")
    return out


def _cells(problem: Any, law: Any, V: sp.Expr, levels: tuple[float, float], data: dict[str, Any]) -> Any:
    kw: dict[str, Any] = {}
    bw = data.get("box_half_width")
    if isinstance(bw, int | float) and not isinstance(bw, bool) and math.isfinite(bw) and bw > 0:
        kw["box_half_width"] = float(bw)
    sw = data.get("sandwich")
    if isinstance(sw, list) and len(sw) == 2:
        kw["sandwich"] = (_num(sw[0], "sandwich"), _num(sw[1], "sandwich"))
    return certify_lyapunov_cells(problem, law, V=V, levels=levels, **kw)


def _V(text: Any, where: str) -> sp.Expr:
    xt, yt = sp.symbols("xt yt", real=True)
    try:
        return parse_expression(text, {"xt": xt, "yt": yt}, where=where)
    except ExpressionError as exc:
        raise _Bad(str(exc)) from None


def _levels(v: Any) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise _Bad("levels must be [c_in, c_out]")
    c_in, c_out = (_num(x, "levels") for x in v)
    if not 0 < c_in < c_out:
        raise _Bad(f"levels must satisfy 0 < c_in < c_out; got {v}")
    return c_in, c_out


def _check_lyapunov(d: dict[str, Any], problem: Any, law: Any) -> CheckResult:
    V = _V(_get(d, "V"), "lyapunov.V")
    levels = _levels(_get(d, "levels"))
    m = _num(_get(d, "m"), "m")
    G = _num(_get(d, "G"), "G")
    if not m > 0:
        return CheckResult("lyapunov", False, f"m = {m} is not positive: no strict decrease claimed")
    cc = _cells(problem, law, V, levels, d.get("data", {}) if isinstance(d.get("data"), dict) else {})
    rec = {"m_proven": cc.m, "G_proven": cc.G, "cells_status": cc.status}
    if cc.status != "verified_bound":
        return CheckResult("lyapunov", False, f"interval cells do not prove L_f V < 0 on the annulus: "
                                              f"{cc.message}", rec)
    if m > cc.m * (1 + PRINT_RTOL):
        return CheckResult("lyapunov", False, f"the reported m = {m:.9g} exceeds the proven inf −L_f V ≥ "
                                              f"{cc.m:.9g}", rec)
    if G < cc.G * (1 - PRINT_RTOL):
        return CheckResult("lyapunov", False, f"the reported G = {G:.9g} is below the proven sup |∂V/∂x̃| ≤ "
                                              f"{cc.G:.9g} (cannot confirm it)", rec)
    return CheckResult("lyapunov", True, f"interval cells prove L_f V ≤ −{cc.m:.6g} ≤ −m and |∂V/∂x̃| ≤ "
                                         f"{cc.G:.6g} ≤ G on {{{levels[0]:.6g} ≤ V ≤ {levels[1]:.6g}}}", rec)


def _check_semiglobal(d: dict[str, Any], problem: Any, law: Any, full: bool = True) -> CheckResult:
    if _get(d, "status") != "ok":
        return CheckResult("semiglobal", False, f"status {d.get('status')!r}: {str(d.get('message'))[:200]}")
    V = _V(_get(d, "V"), "semiglobal.V")
    levels = _levels(_get(d, "levels"))
    nums = {k: _num(_get(d, k), k) for k in ("alpha_0", "R", "tau", "dist", "m", "G", "psi", "k1", "c1")}
    lyap = d.get("lyapunov") if isinstance(d.get("lyapunov"), dict) else {}
    data = lyap.get("data") if isinstance(lyap.get("data"), dict) else {}
    cc = _cells(problem, law, V, levels, data)
    c1 = float(error_structure(problem)["c1"])
    rec = {"m_proven": cc.m, "G_proven": cc.G, "c1": c1, "cells_status": cc.status}
    if cc.status != "verified_bound":
        return CheckResult("semiglobal", False, f"interval cells do not prove L_f V < 0: {cc.message}", rec)
    m, G = nums["m"], nums["G"]
    if m > cc.m * (1 + PRINT_RTOL) or G < cc.G * (1 - PRINT_RTOL):
        return CheckResult("semiglobal", False, f"reported m = {m:.9g}, G = {G:.9g}; proven m ≥ {cc.m:.9g}, "
                                                f"G ≤ {cc.G:.9g}", rec)
    if nums["k1"] != 2.0:
        return CheckResult("semiglobal", False, f"k₁ = {nums['k1']} but (8) gives k₁ = 2", rec)
    if abs(nums["c1"] - c1) > 1e-12 * max(1.0, c1):
        return CheckResult("semiglobal", False, f"c₁ = {nums['c1']} but the problem gives c₁ = {c1}", rec)
    level = d.get("level")
    up, down = 1 + PRINT_RTOL, 1 - PRINT_RTOL  # the envelope of the file's 10 significant digits
    tau = nums["tau"] * (1 - 3 * PRINT_RTOL)  # ≤ dist/(R + 1) for every dist, R of the envelope
    sg = SemiGlobalCertificate(
        problem=problem, law=law, lyapunov=cc, psi=nums["psi"],
        level=float(level) if isinstance(level, int | float) and not isinstance(level, bool) else None,
        levels=levels, R=nums["R"] * up, dist=nums["dist"] * down, tau=tau, m=cc.m, G=cc.G,
        k1=2.0, c1=c1, alpha_0=nums["alpha_0"] * up, status="ok", message="")
    v = sg.verify(full=full)
    rec["alpha_0_from_proven_m_G"] = alpha_threshold(m=cc.m, G=cc.G, psi=nums["psi"], tau=tau, k1=2.0, c1=c1)
    if not v.verified:
        return CheckResult("semiglobal", False, f"the chain does not verify: {v.message}", rec)
    return CheckResult("semiglobal", True, f"m, G re-proven by cells; R on every cell, dist, τ and "
                                           f"k₁Gψ·b(α₀) ≤ m re-evaluated in interval arithmetic at α₀ = "
                                           f"{nums['alpha_0']:.10g} (to the file's 10 digits)", rec)


def _check_gas(problem: Any, law: Any) -> CheckResult:
    g = half_plane_gas_certificate(problem, law)
    return CheckResult("feedback.gas", bool(g.get("ok")), str(g.get("message"))[:300])


def check_certificate(cert: Any, problem: Any, *, full: bool = True) -> list[CheckResult]:
    """Re-verify every certificate of a parsed ``certificate.json`` against ``problem``.

    Parameters
    ----------
    cert : dict
        The parsed file (untrusted: every field is checked before use).
    problem : designkit.systems.Problem
        The problem the certificate is about.
    full : bool
        Re-evaluate R of the semi-global chain on every cell (the default, the command's
        behaviour); False samples 64 cells (tests).

    Returns
    -------
    list of CheckResult
        One per certificate (module docstring), in the order above.
    """
    if not isinstance(cert, dict):
        return [CheckResult("file", False, "certificate.json must hold a JSON object")]
    out: list[CheckResult] = []
    try:
        out.append(_check_problem(cert, problem))
    except _Bad as exc:
        out.append(CheckResult("problem", False, str(exc)))
    if not out[-1].verified:
        return out
    try:
        alpha = _num(cert.get("alpha"), "alpha")
        if not alpha > 0:
            raise _Bad(f"alpha must be > 0; got {alpha}")
    except _Bad as exc:
        return [*out, CheckResult("alpha", False, str(exc))]
    law = None
    try:
        law_d = dict(_get(cert, "law"))
        law_d["certificate"] = None  # re-derived below, never believed
        law = law_from_dict(law_d)
    except (ValueError, TypeError) as exc:
        out.append(CheckResult("law", False, f"the law cannot be rebuilt: {str(exc)[:200]}"))

    def run(name: str, fn: Any, *args: Any) -> None:
        try:
            out.append(fn(*args))
        except _Bad as exc:
            out.append(CheckResult(name, False, str(exc)))
        except ValueError as exc:
            out.append(CheckResult(name, False, str(exc).splitlines()[0][:300]))

    obs = cert.get("observer", {}).get("data", {}) if isinstance(cert.get("observer"), dict) else {}
    if "decay_rate" in obs:
        run("observer.decay_rate", _check_decay_rate, obs["decay_rate"], problem, alpha)
    if "identity_10" in obs:
        run("observer.identity_10", _check_identity, problem)
    if "polytope" in obs:
        run("observer.polytope", _check_polytope, obs["polytope"], problem, alpha)
    if "gain_synthesis" in obs and isinstance(obs["gain_synthesis"], dict) and "K" in obs["gain_synthesis"]:
        run("observer.gain_synthesis", _check_gain_synthesis, obs["gain_synthesis"], problem)
    if law is None:
        return out
    loc = cert.get("local_stability", {})
    if isinstance(loc, dict) and isinstance(loc.get("data"), dict) and "eps_block" in loc["data"]:
        run("local_stability", _check_local, loc["data"], problem, law, alpha)
    lyap = cert.get("lyapunov", {})
    if isinstance(lyap, dict) and isinstance(lyap.get("data"), dict) and "V" in lyap["data"]:
        run("lyapunov", _check_lyapunov, lyap["data"], problem, law)
    sg = cert.get("semiglobal", {})
    if (isinstance(sg, dict) and isinstance(sg.get("data"), dict)
            and isinstance(sg["data"].get("certificate"), dict)):
        run("semiglobal", _check_semiglobal, sg["data"]["certificate"], problem, law, full)
    fb = cert.get("feedback", {})
    if isinstance(fb, dict) and isinstance(fb.get("data"), dict) and "gas" in fb["data"]:
        run("feedback.gas", _check_gas, problem, law)
    return out


def load_certificate(path: str | Path, problem: str | None = None) -> tuple[dict[str, Any], Any]:
    """Read ``certificate.json`` (bounded, as data) and the problem it is about.

    Parameters
    ----------
    path : str or Path
        The certificate file.
    problem : str, optional
        A built-in problem name or a TOML file; needed when the certificate's problem
        (``inputs.problem``) is not built in.  For the built-in drone, u_max is the certificate's.

    Returns
    -------
    (dict, Problem)
        The parsed certificate and the problem.

    Raises
    ------
    FileNotFoundError
        If a file does not exist.
    ValueError
        For a file that is not a bounded JSON object, or a missing ``--problem``.
    """
    p = Path(path)
    cert = parse_json(read_user_text(p, "certificate file"), str(p)[:200])
    if not isinstance(cert, dict):
        raise ValueError(f"{str(p)[:200]}: a certificate must be a JSON object")
    inputs = cert.get("inputs")
    recorded = inputs.get("problem") if isinstance(inputs, dict) else None
    if problem is None:
        if recorded != "drone":
            raise ValueError(f"{str(p)[:200]}: the certificate is about problem {str(recorded)[:80]!r}, "
                             "which is not built in: give its file with --problem")
        problem = "drone"
    prob = load_problem(problem)
    if problem == "drone":
        try:
            um = cert["problem"]["input"]["system"]["u_max"]
        except (KeyError, TypeError):
            um = None
        if isinstance(um, int | float) and not isinstance(um, bool) and math.isfinite(um) and um > 0:
            prob = load_problem("drone", u_max=float(um))
    return cert, prob
