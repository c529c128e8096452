"""The certificate report: one self-contained HTML page, ``certificate.json`` and the figures.

``build_report(problem, law, alpha, out, quick, cache)`` runs every stage of the pipeline (each
stage hands a :class:`designkit.sections.SectionResult`), the paper's claims of ``proofs/``, and
writes ``report.html``, ``certificate.json`` and ``figures/`` to ``out``.  ``designkit report`` is
its command-line face.
"""

from designkit.report.build import ProgressHooks, RenderedSection, ReportResult, build_report
from designkit.report.stages import REQUIRED_RULE, REQUIRED_SECTIONS, STAGES, claim_is_required

__all__ = [
    "REQUIRED_RULE",
    "REQUIRED_SECTIONS",
    "STAGES",
    "ProgressHooks",
    "RenderedSection",
    "ReportResult",
    "build_report",
    "claim_is_required",
]
