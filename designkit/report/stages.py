"""The stages of the certificate report, in order, and the verdict rule.

Each :class:`Stage` names the section function it runs — imported statically, so a renamed or
missing function is an import error, not a silent gap in the report — and
:func:`run_stage` calls it as ``stage.section(ctx)`` with the report's
:class:`~designkit.report.context.ReportContext`.  A section that raises, or returns something
other than a :class:`~designkit.sections.SectionResult`, becomes a section with status
``"failed"`` and the error as message: one stage's failure is shown, never hidden, and never
stops the others.

Which results are *required* for the verdict is defined here, next to the stage list, in
:data:`REQUIRED_SECTIONS` and :func:`claim_is_required`, and printed on the page.
"""

from __future__ import annotations

import importlib
import math
import pkgutil
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import proofs
from designkit.claims import ClaimResult
from designkit.report.context import INPUT_STEPS, ReportContext
from designkit.report.sections import (
    embedding,
    feedback,
    kalman_comparison,
    local_stability,
    lyapunov,
    observability,
    observer,
    problem,
    semiglobal,
    simulations,
    sweep_picture,
    switching,
)
from designkit.sections import SectionResult

__all__ = [
    "Stage",
    "StageRun",
    "STAGES",
    "REQUIRED_SECTIONS",
    "REQUIRED_RULE",
    "claim_is_required",
    "run_stage",
    "run_paper_claims",
    "merge_claims",
    "MergedClaim",
]


@dataclass(frozen=True)
class Stage:
    """One report stage: its key, its title, what it shows and the section function it runs.

    Parameters
    ----------
    key : str
        The section's key in ``certificate.json``.
    title : str
        The progress line's title (the page shows the section's own title when it gives one).
    shows : str
        What the section shows, in the paper's notation.
    section : callable
        ``section(ctx: ReportContext) -> SectionResult``.
    needs : tuple of str, optional
        The inputs of the context it cannot run without (``"law"``, ``"observer"``): when one has
        no solution (``ctx.unavailable``) the stage is reported as not built, with the reason,
        instead of being run.
    """

    key: str
    title: str
    shows: str
    section: Callable[[ReportContext], SectionResult]
    needs: tuple[str, ...] = ()

    @property
    def entry_point(self) -> str:
        """The dotted name of the section function (``designkit.report.sections.<key>.section``)."""
        return f"{self.section.__module__}.{self.section.__qualname__}"


STAGES: tuple[Stage, ...] = (
    Stage("problem", "The problem",
          "models (1), (4) and the embedding (5), the target", problem.section),
    Stage("embedding", "Derivations: moving frame, embedding, identities",
          "the moving-frame reduction (3)→(4), the embedding (5), the identities (8), "
          "KC = A′ + αe₁₁ and (10), each with its check", embedding.section),
    Stage("observability", "Observability",
          "rank table, the singular input set, indistinguishable trajectories (Figure 1), the "
          "Gramian along the closed loop", observability.section),
    Stage("feedback", "The feedback law",
          "the law's formula, u over the plane, its GAS evidence", feedback.section, ("law",)),
    Stage("observer", "The observer",
          "K, the decay-rate LMIs, the infeasibility certificate at the singular input",
          observer.section),
    Stage("local_stability", "Local stability at the target",
          "the Jacobian of (8) at P*, its eigenvalues, Section 3.1", local_stability.section,
          ("law", "observer")),
    Stage("lyapunov", "The Lyapunov certificate",
          "V for (9), the levels, m and G, re-verified", lyapunov.section, ("law",)),
    Stage("semiglobal", "Theorem 2: the semi-global α₀",
          "R, τ, m, G and the certified α₀, validated by Monte Carlo",
          sweep_picture.with_sweep_picture(semiglobal.section, psi=semiglobal.DEFAULT_PSI),
          ("law", "observer")),
    Stage("simulations", "The paper's Figure 2, reproduced",
          "α = 30 and α = 0.5 from (x, y, θ) = (3, 5, π/4), ẑ(0) = (−7, 5, 4)", simulations.section,
          ("law", "observer")),
    Stage("kalman_comparison", "Constant gain against the Kalman-like observer",
          "fractions converged, median times, λ_min(S) along the loop (not required)",
          kalman_comparison.section, ("law",)),
    Stage("switching", "Stabilization at an unobservable target by switching",
          "the dissipative observer L(u) certified for every u; the switching loop's convergence "
          "observed", switching.section),
)

#: Sections whose results Theorem 2's certificate rests on.  ``verified`` needs each of them to
#: have status "ok"; the simulations and the observability diagnostics illustrate the theorem
#: (their claims are shown, but do not gate the verdict).
REQUIRED_SECTIONS: tuple[str, ...] = (
    "problem", "embedding", "feedback", "observer", "local_stability", "lyapunov", "semiglobal",
    "switching",
)

REQUIRED_RULE = (
    "A claim is required when it is one of the paper's claims checked in proofs/ or a claim "
    "returned by one of the sections Theorem 2's certificate rests on ("
    + ", ".join(REQUIRED_SECTIONS)
    + "). The report is verified only when every required claim has status PASS and every one "
    "of those sections was built and ran (status ok) or does not apply to the problem (status "
    "'not applicable', with the reason shown). Claims of the other sections "
    "(observability diagnostics, simulations) are listed but do not gate the verdict."
)


def claim_is_required(sources: tuple[str, ...] | list[str]) -> bool:
    """Whether a claim reported by ``sources`` is required for the verdict (:data:`REQUIRED_RULE`).

    Parameters
    ----------
    sources : tuple or list of str
        ``"proofs"`` and/or section keys that reported the claim.

    Returns
    -------
    bool
        True when one source is ``"proofs"`` or one of :data:`REQUIRED_SECTIONS`.
    """
    return any(s == "proofs" or s in REQUIRED_SECTIONS for s in sources)


# ---------------------------------------------------------------------------------------------
# running a stage
# ---------------------------------------------------------------------------------------------


@dataclass
class StageRun:
    """A stage's SectionResult (its own, or the report's ``failed`` stand-in) and its timing.

    Parameters
    ----------
    stage : Stage
        The stage.
    section : SectionResult
        What it produced.
    duration_s : float
        Its wall-clock time.
    traceback : str, optional
        The traceback when the section raised.
    """

    stage: Stage
    section: SectionResult
    duration_s: float
    traceback: str = ""


def run_stage(stage: Stage, ctx: ReportContext) -> StageRun:
    """Run ``stage.section(ctx)`` under the failure rules of the module docstring.

    Parameters
    ----------
    stage : Stage
        The stage.
    ctx : ReportContext
        The report's resolved inputs.

    Returns
    -------
    StageRun
        The section (status ``"failed"`` with the error when the section raised or returned
        something else than a SectionResult), the wall-clock time and the traceback, if any.
    """
    t0 = time.perf_counter()
    replaced = switching.replaced_reason(ctx.problem, stage.key)  # the switching design's problems
    if replaced:
        return StageRun(stage, SectionResult(key=stage.key, title=stage.title, status="not applicable",
                                             message=replaced), time.perf_counter() - t0)
    missing = [n for n in stage.needs if getattr(ctx, n, None) is None]
    if missing:
        why = "; ".join(f"needs the {n} from the {INPUT_STEPS.get(n, n)}, which has no solution: "
                        f"{ctx.unavailable.get(n, 'no ' + n)}" for n in missing)
        return StageRun(stage, SectionResult(key=stage.key, title=stage.title, status="not built",
                                             message=why), time.perf_counter() - t0)
    try:
        res = stage.section(ctx)
    except Exception as exc:
        return StageRun(stage, SectionResult(
            key=stage.key, title=stage.title, status="failed",
            message=f"{stage.entry_point} raised {type(exc).__name__}: {exc}"),
            time.perf_counter() - t0, traceback.format_exc())
    dt = time.perf_counter() - t0
    if not isinstance(res, SectionResult):
        return StageRun(stage, SectionResult(
            key=stage.key, title=stage.title, status="failed",
            message=f"{stage.entry_point} returned {type(res).__name__}, not a SectionResult"), dt)
    if res.status not in ("ok", "failed", "not built", "not applicable"):
        res.message = f"unknown status {res.status!r} reported as failed. {res.message}".strip()
        res.status = "failed"
    if res.key != stage.key:
        res.message = (f"(the stage labelled its section {res.key!r}; stored as {stage.key!r}) "
                       + res.message).strip()
        res.key = stage.key
    if not res.title:
        res.title = stage.title
    bad = [c for c in res.claims if not isinstance(c, ClaimResult)]
    if bad:
        res.claims = [c for c in res.claims if isinstance(c, ClaimResult)]
        res.status = "failed"
        res.message = (f"{len(bad)} claim(s) were not ClaimResult objects and were dropped. "
                       + res.message).strip()
    return StageRun(stage, res, dt)


# ---------------------------------------------------------------------------------------------
# the paper's claims (proofs/)
# ---------------------------------------------------------------------------------------------


def run_paper_claims(on_result: Callable[[str, ClaimResult], None] | None = None,
                     on_start: Callable[[str, int, int], None] | None = None) -> list[ClaimResult]:
    """Run every claim module of ``proofs/`` (as ``proofs.run_all`` does), one at a time.

    Unlike ``proofs.run_all`` a module that fails to import, or whose ``check()`` raises, does not
    stop the others: it becomes a NOT VERIFIED claim with the error as evidence.  The claim
    modules are discovered in ``proofs/`` by name, which is that package's contract (one module
    per claim of the paper); they are imported by name because they are data to this loop.

    Parameters
    ----------
    on_result : callable or None, optional
        ``on_result(module_name, claim)`` after each claim.
    on_start : callable or None, optional
        ``on_start(module_name, i, n)`` before each claim.

    Returns
    -------
    list of ClaimResult
        One claim per module of ``proofs/`` that defines ``check`` and ``CLAIM_ID``, in name order.
    """
    names = sorted(i.name for i in pkgutil.iter_modules(proofs.__path__) if not i.name.startswith("_"))
    out: list[ClaimResult] = []
    for i, name in enumerate(names):
        if on_start is not None:
            on_start(name, i, len(names))
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(f"proofs.{name}")
        except Exception as exc:
            res = ClaimResult(id=name, statement=f"proofs/{name}.py", method="import",
                              status="NOT VERIFIED",
                              evidence={"error": f"import failed: {type(exc).__name__}: {exc}"},
                              duration_s=time.perf_counter() - t0)
        else:
            if not (hasattr(mod, "check") and hasattr(mod, "CLAIM_ID")):
                continue
            try:
                res = mod.check()
                if not isinstance(res, ClaimResult):
                    raise TypeError(f"check() returned {type(res).__name__}, not a ClaimResult")
            except Exception as exc:
                res = ClaimResult(id=str(mod.CLAIM_ID), statement=str(getattr(mod, "STATEMENT", "")),
                                  method=str(getattr(mod, "METHOD", "")), status="NOT VERIFIED",
                                  evidence={"error": f"{type(exc).__name__}: {exc}"},
                                  section=str(getattr(mod, "SECTION", "")),
                                  duration_s=time.perf_counter() - t0)
        out.append(res)
        if on_result is not None:
            on_result(name, res)
    return out


_RANK = {"FAIL": 0, "NOT VERIFIED": 1, "PASS": 2}


@dataclass
class MergedClaim:
    """A claim with every source that reported it (``"proofs"`` or section keys).

    Parameters
    ----------
    claim : ClaimResult
        The claim (the worst status when sources disagree).
    sources : list of str, optional
        ``"proofs"`` and/or section keys.
    disagreement : str, optional
        Which sources reported another status.
    """

    claim: ClaimResult
    sources: list[str] = field(default_factory=list)
    disagreement: str = ""

    @property
    def required(self) -> bool:
        """Whether the claim gates the verdict (:func:`claim_is_required` of its sources)."""
        return claim_is_required(self.sources)

    def to_dict(self) -> dict[str, Any]:
        """The claim's JSON with ``sources``, ``required`` and any ``disagreement``."""
        d = self.claim.to_dict()
        m = self.claim.margin
        if m is not None and not isinstance(d["margin"], str) and not math.isfinite(m):
            d["margin"] = "nan" if math.isnan(m) else ("inf" if m > 0 else "-inf")
        d["sources"] = list(self.sources)
        d["required"] = self.required
        if self.disagreement:
            d["disagreement"] = self.disagreement
        return d


def merge_claims(groups: list[tuple[str, list[ClaimResult]]]) -> list[MergedClaim]:
    """Deduplicate claims by id over ``(source, claims)`` groups, in first-seen order.

    When two sources report the same id with different statuses, the worse status is kept
    (FAIL < NOT VERIFIED < PASS) and the disagreement is recorded.

    Parameters
    ----------
    groups : list of (str, list of ClaimResult)
        ``(source, claims)`` pairs; the source is ``"proofs"`` or a section key.

    Returns
    -------
    list of MergedClaim
        One per claim id, in the order first seen.
    """
    merged: dict[str, MergedClaim] = {}
    for source, claims in groups:
        for c in claims:
            if c.id not in merged:
                merged[c.id] = MergedClaim(c, [source])
                continue
            mc = merged[c.id]
            if source not in mc.sources:
                mc.sources.append(source)
            if c.status != mc.claim.status:
                note = f"{source} reports {c.status}"
                mc.disagreement = f"{mc.disagreement}; {note}" if mc.disagreement else note
                if _RANK[c.status] < _RANK[mc.claim.status]:
                    mc.claim = c
    return list(merged.values())
