"""The unit in which each report section hands its results to the report.

Each module ``designkit.report.sections.<key>`` exposes

    section(ctx: ReportContext) -> SectionResult

returning JSON-ready ``data`` (stored under ``key`` in ``certificate.json``), matplotlib
``figures`` (named, drawn by the section), the ``claims`` it checked, and a ``status``.
A section that fails returns ``status="failed"`` with a message instead of raising (and one that
raises anyway is turned into such a section by :func:`designkit.report.stages.run_stage`).
This type lives at the base of the package so that the report layer and its tests share it
without importing the report.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from designkit.claims import ClaimResult

__all__ = ["SectionResult", "SectionStatus"]

SectionStatus = Literal["ok", "failed", "not built", "not applicable"]


@dataclass
class SectionResult:
    """Results of one report stage.

    Attributes
    ----------
    key : str
        Top-level key in ``certificate.json`` (``"observability"``, ``"feedback"``, …).
    title : str
        Section title on the HTML page.
    data : dict
        JSON-ready results (numbers, lists, strings; no numpy or sympy objects).
    figures : dict[str, matplotlib.figure.Figure]
        Named figures; the report writes each as inline SVG and as its own SVG/PNG file.
    claims : list[ClaimResult]
        Claims this stage checked (they go to the summary table).
    status : "ok" | "failed" | "not built" | "not applicable"
        ``"not applicable"`` means the stage's mathematics does not apply to this problem (e.g.
        the paper's moving frame for a system that has none); ``message`` then says why.  It is
        not a failure: a required section that is not applicable does not gate the verdict.
    message : str
        Why a stage failed, what it skipped, or why it does not apply.
    math : dict[str, str]
        Named formulas as sympy-printable strings or LaTeX-free sympy ``srepr``-able objects for
        MathML rendering (e.g. {"A z + u B z + b": "..."}); optional.
    text : str
        A short paragraph of prose (plain text) shown under the title; optional.
    """

    key: str
    title: str
    data: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    claims: list[ClaimResult] = field(default_factory=list)
    status: SectionStatus = "ok"
    message: str = ""
    math: dict[str, Any] = field(default_factory=dict)
    text: str = ""
