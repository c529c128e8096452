"""Report section ``"local_stability"``: the Jacobian of (8) at P*, its eigenvalues, Section 3.1.

The mathematics is :func:`designkit.certificates.local.local_stability` (exact Jacobian blocks,
Routh–Hurwitz with α symbolic) and its claim; this module draws the eigenvalues and packs the
section.
"""

from __future__ import annotations

import numpy as np

from designkit.certificates.local import claim_local_stability, local_stability
from designkit.report.context import ReportContext
from designkit.sections import SectionResult

__all__ = ["section"]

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
