"""Report section ``"lyapunov"``: V for (9) on an annulus, its levels, m and G, re-verified.

The certificate is :func:`designkit.certificates.lyapunov.certify_lyapunov` (SOS for a
piecewise-rational law, interval cells otherwise) and its :meth:`verify`; this module turns it
into the claim ``lyapunov_annulus``, draws the level sets and packs the section.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.base import LyapunovCertificate
from designkit.certificates.lyapunov import LYAPUNOV_STATEMENT, certify_lyapunov, lyapunov_summary
from designkit.claims import ClaimResult
from designkit.report.context import ReportContext
from designkit.report.sections import lyapunov_general
from designkit.sections import SectionResult
from designkit.systems import Problem

__all__ = ["section", "lyapunov_section"]

TITLE = "Strict Lyapunov function on an annulus (Section 3.3: m and G)"


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"lyapunov"`` with the report's settings (degree 6; 4 in quick mode).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, quick).

    Returns
    -------
    SectionResult
        Key ``"lyapunov"``; see :func:`lyapunov_section` (the drone) and
        :func:`designkit.report.sections.lyapunov_general.section` (any other problem).
    """
    if ctx.is_designed:
        return lyapunov_general.section(ctx)
    return lyapunov_section(ctx)


def lyapunov_section(ctx: ReportContext, *, degree: int = 6) -> SectionResult:
    """Section ``"lyapunov"``: the annulus certificate (SOS or cells), level-set figure, claim.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, quick: SOS degree 4).
    degree : int, optional
        Degree of V on the SOS path.

    Returns
    -------
    SectionResult
        Key ``"lyapunov"``; status ``"ok"`` when the certificate re-verifies, ``"not built"``
        when no engine applies to the law, ``"failed"`` (with the message) otherwise or when a
        computation raises.
    """
    problem, law = ctx.problem, ctx.law
    title = TITLE
    try:
        cert = certify_lyapunov(problem, law, degree=degree, quick=ctx.quick)
        summ = lyapunov_summary(cert)
        ok = summ["verified"]
        claim = ClaimResult(
            id="lyapunov_annulus", statement=LYAPUNOV_STATEMENT, method=cert.method,
            status="PASS" if ok else ("NOT VERIFIED" if cert.status in ("not built", "failed", "solver_error")
                                      else "FAIL"),
            evidence={k: summ[k] for k in ("levels", "m", "G", "status", "verified", "message")},
            margin=summ["verification"].get("margin"), section="3.3", duration_s=cert.solve_time_s)
        figs = {}
        if ok:
            figs["lyapunov_level_sets"] = _level_figure(problem, cert)
        status = "ok" if ok else ("not built" if cert.status == "not built" else "failed")
        return SectionResult(key="lyapunov", title=title, data=summ, figures=figs, claims=[claim],
                             status=status, message="" if ok else cert.message,
                             text=cert.message)
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="lyapunov", title=title, status="failed",
                             message=f"{type(exc).__name__}: {exc}")


def _level_figure(problem: Problem, cert: LyapunovCertificate) -> Any:
    """Level sets of V around the target with the certified annulus c_in ≤ V ≤ c_out shaded."""
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    xt, yt = sp.symbols("xt yt", real=True)
    Vf = sp.lambdify((xt, yt), cert.V, "numpy")
    x0, y0 = (float(v) for v in problem.feedback_target)
    R = float(cert.data.get("rho_out", 4 * problem.r)) * 1.1
    g = np.linspace(-R, R, 241)
    X, Y = np.meshgrid(x0 + g, y0 + g)
    Z = np.asarray(Vf(X, Y), float) * np.ones_like(X)
    fig = Figure(figsize=(5.2, 4.6))
    ax = fig.add_subplot(1, 1, 1)
    c_in, c_out = cert.levels
    ax.contourf(X, Y, Z, levels=[c_in, c_out], colors=["#cfe3f7"])
    cs = ax.contour(X, Y, Z, levels=sorted({c_in, c_out, *np.linspace(c_in, c_out, 5)[1:-1]}),
                    colors="C0", linewidths=0.8)
    ax.clabel(cs, fontsize=6, fmt="%.3g")
    th = np.linspace(0, 2 * np.pi, 200)
    for rr, lab in ((cert.data.get("rho_in"), "ρ_in"), (cert.data.get("rho_out"), "ρ_out")):
        if rr:
            ax.plot(x0 + rr * np.cos(th), y0 + rr * np.sin(th), "k--", lw=0.6)
            ax.annotate(lab, (x0 + rr * 0.71, y0 + rr * 0.71), fontsize=7)
    ax.axvline(x0, color="0.6", lw=0.6)
    ax.plot([x0], [y0], "k+")
    ax.set_aspect("equal")
    ax.set_xlabel("x̃")
    ax.set_ylabel("ỹ")
    ax.set_title(f"Level sets of V; annulus {c_in:.3g} ≤ V ≤ {c_out:.3g} (L_f V ≤ −{cert.m:.2g})", fontsize=8)
    fig.tight_layout()
    return fig
