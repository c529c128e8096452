"""Report section ``"lyapunov"`` for a problem other than the drone: the law's certificate, re-verified.

The feedback system (9) of a designed law carries a certificate: a region of attraction
{V = δz'Pδz ≤ c} on which V̇ < 0 (:mod:`designkit.certificates.region`, computed by the feedback
design or by the report's inputs step), or, for a drone-like problem, the global half-plane
certificate.  It is not read back: :func:`designkit.certificates.general.law_certificate_check`
proves the stated level again from scratch (interval cells, then ``verify()``), compares the
recomputed P with the stated one and, as an independent numerical cross-check, samples V̇ on
the region; the half-plane certificate is recomputed from the law's sympy view.  A law without a
certified region (e.g. the centre case at an input bound) is reported as such, with the reason.
"""

from __future__ import annotations

from typing import Any

from designkit.certificates.general import law_certificate_check
from designkit.claims import timed_check
from designkit.report.context import ReportContext
from designkit.sections import SectionResult

__all__ = ["section"]

TITLE = "The feedback law's certificate for (9), re-verified"








def section(ctx: ReportContext) -> SectionResult:
    """Section ``"lyapunov"`` for a designed problem (module docstring).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, quick).

    Returns
    -------
    SectionResult
        Key ``"lyapunov"``; ``"ok"`` when the certificate re-verifies, ``"failed"`` (with the
        reason: none, a level that does not re-prove, the centre case) otherwise.
    """
    problem, law = ctx.problem, ctx.law
    try:
        chk = law_certificate_check(problem, law, quick=ctx.quick)

        def body() -> tuple[bool, dict[str, Any], float | None]:
            samp = chk.get("sampled") or {}
            m = samp.get("max_vdot_over_V")
            return chk["verified"], {k: v for k, v in chk.items() if k != "steps"}, (
                -float(m) if isinstance(m, float) else None)

        claim = timed_check(
            "law_region_certificate",
            "The feedback system (9) with this law is asymptotically stable at z*_F with the certified "
            "region: V̇ < 0 on {0 < V ≤ c} (or globally, for the half-plane certificate), re-verified",
            chk.get("method") or "no certificate", "3.2", body)
        status = "ok" if chk["verified"] else "failed"
        return SectionResult(key="lyapunov", title=TITLE, data=chk, claims=[claim], status=status,
                             message=chk.get("message", ""),
                             text=(f"Certificate kind: {chk['kind']}; "
                                   f"{'re-verified' if chk['verified'] else 'not verified'}. "
                                   + (chk.get("method") or "")))
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="lyapunov", title=TITLE, status="failed",
                             message=f"{type(exc).__name__}: {exc}")
