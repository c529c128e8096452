"""Report section ``"local_stability"``: the Jacobian of (8) at P*, its eigenvalues, Section 3.1.

The mathematics is :func:`designkit.certificates.local.local_stability` (exact Jacobian blocks,
Routh–Hurwitz with α symbolic) and its claim; this module draws the eigenvalues and packs the
section.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from designkit.certificates.local import (
    CoupledLocalResult,
    claim_local_stability,
    coupled_local_stability,
    local_stability,
)
from designkit.claims import timed_check
from designkit.report.context import ReportContext
from designkit.sections import SectionResult

__all__ = ["section", "general_section"]

TITLE = "Local asymptotic stability at P* (Section 3.1)"


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"local_stability"``: Jacobian blocks at P*, eigenvalues (figure), the conclusion
    of Section 3.1 and its claim.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, α).

    Returns
    -------
    SectionResult
        Key ``"local_stability"``; status ``"ok"`` when the result is ``ok`` and its independent
        finite-difference check verifies, ``"failed"`` (with the message) otherwise or when a
        computation raises.
    """
    if ctx.is_designed:  # any problem: the coupled loop (7) with the designed gain
        return general_section(ctx)
    problem, law, alpha = ctx.problem, ctx.law, ctx.alpha
    try:
        from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

        res = local_stability(problem, law, alpha=alpha)
        v = res.verify()
        fig = Figure(figsize=(4.6, 3.6))
        ax = fig.add_subplot(1, 1, 1)
        e = np.array(res.eps_eigenvalues, dtype=complex)
        z = np.array(res.zhat_eigenvalues_numeric, dtype=complex)
        ax.axvline(0, color="0.6", lw=0.8)
        ax.axhline(0, color="0.6", lw=0.8)
        if e.size:
            ax.plot(e.real, e.imag, "o", label="ε-block  A + u_max B − KC")
        if z.size:
            ax.plot(z.real, z.imag, "s", mfc="none", ms=9, label="ẑ-block (±i u_max)")
        ax.set_xlabel("Re λ")
        ax.set_ylabel("Im λ")
        ax.set_title(f"Jacobian of (8) at P*, α = {alpha:g}")
        ax.legend(fontsize=7)
        fig.tight_layout()
        claims = [claim_local_stability(problem, law, alpha)]
        return SectionResult(
            key="local_stability", title=TITLE,
            data=res.to_dict(), figures={"local_eigenvalues": fig}, claims=claims,
            status="ok" if res.status == "ok" and v.verified else "failed",
            message=res.message or ("" if v.verified else v.message), text=res.conclusion,
        )
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="local_stability", title=TITLE, status="failed",
                             message=f"{type(exc).__name__}: {exc}")


GENERAL_TITLE = "Local stability of the coupled loop (7) at (z*, ẑ = z*)"


def _eig_figure(res: CoupledLocalResult) -> Any:
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    fig = Figure(figsize=(4.6, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    ax.axvline(0, color="0.6", lw=0.8)
    ax.axhline(0, color="0.6", lw=0.8)
    for (name, b), mk in zip(((k, v) for k, v in res.blocks.items() if isinstance(v, dict)),
                             ("o", "s", "^"), strict=False):
        e = np.array(b["eigenvalues"], float).reshape(-1, 2)
        ax.plot(e[:, 0], e[:, 1], mk, mfc="none", ms=8, label=name)
    ax.set_xlabel("Re λ")
    ax.set_ylabel("Im λ")
    ax.set_title("Jacobian of (7) at (z*, z*), by block", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def general_section(ctx: ReportContext) -> SectionResult:
    """Section ``"local_stability"`` for a designed observer: the Jacobian of (7) in n dimensions.

    :func:`designkit.certificates.local.coupled_local_stability` with the designed gain K: the
    blocks M* = A + u*B − KC, J_FF (and J_OO), their exact Routh–Hurwitz verdicts and numpy
    eigenvalues, the conclusion (exponential, or the centre case), re-checked by finite
    differences of the numpy field.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, the designed observer).

    Returns
    -------
    SectionResult
        Key ``"local_stability"``; ``"ok"`` when stable and re-verified, ``"not applicable"``
        when the feedback coordinates are not a closed subsystem, ``"failed"`` otherwise.
    """
    problem, law = ctx.problem, ctx.law
    try:
        K = np.asarray(ctx.observer.at(1.0))
        res = coupled_local_stability(problem, law, K)
        if res.status == "not applicable":
            return SectionResult(key="local_stability", title=GENERAL_TITLE, status="not applicable",
                                 message=res.message, data=res.to_dict())
        v = res.verify()

        def body() -> tuple[bool, dict[str, Any], float | None]:
            ok = res.status == "ok" and v.verified
            return ok, {"kind": res.kind, "rate": res.rate, "message": res.message,
                        "finite_difference_check": v.to_dict()}, (
                res.rate if res.kind == "exponential" else v.margin)

        claim = timed_check(
            "coupled_loop_local_stability",
            "The coupled loop (7) with the designed gain K is locally stable at (z*, ẑ = z*): every "
            "eigenvalue of its Jacobian has Re < 0 (exponential), or the centre case with M* Hurwitz "
            "and the center manifold {ε = 0} carrying (9)",
            "exact Routh–Hurwitz on each block (rationals of the stored doubles), numpy eigenvalues, "
            "central finite differences of the numpy field of (7)", "3.1", body)
        data = res.to_dict()
        ok = res.status == "ok" and v.verified
        figs = {"local_eigenvalues": _eig_figure(res)} if any(
            isinstance(b, dict) for b in res.blocks.values()) else {}
        return SectionResult(key="local_stability", title=GENERAL_TITLE, data=data,
                             figures=figs, claims=[claim],
                             status="ok" if ok else "failed",
                             message="" if ok else (res.message if res.status != "ok" else v.message),
                             text=res.message)
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="local_stability", title=GENERAL_TITLE, status="failed",
                             message=f"{type(exc).__name__}: {exc}")
