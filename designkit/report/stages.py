"""The stages of the certificate report, found and called defensively.

Each stage is a function of some designkit subpackage returning a
:class:`designkit.sections.SectionResult`.  The report imports each one lazily: a stage whose
module or function does not exist yet gives a section with status ``"not built"`` (shown on the
page, never silently dropped); a stage that raises, or returns something other than a
``SectionResult``, gives status ``"failed"`` with the message.

Which results are *required* for the verdict is defined here, in :data:`REQUIRED_SECTIONS` and
:func:`claim_is_required`, and printed on the page.
"""

from __future__ import annotations

import importlib
import inspect
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from designkit.claims import ClaimResult
from designkit.sections import SectionResult

__all__ = [
    "Stage",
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
    """One report stage: where its function lives and what its section shows."""

    key: str
    title: str
    module: str
    function: str
    shows: str
    issue: int

    @property
    def entry_point(self) -> str:
        return f"{self.module}.{self.function}"


STAGES: tuple[Stage, ...] = (
    Stage("problem", "The problem", "designkit.symbolic", "problem_report_data",
          "models (1), (4) and the embedding (5), the target", 2),
    Stage("embedding", "Derivations: moving frame, embedding, identities", "designkit.symbolic",
          "report_data", "the moving-frame reduction (3)→(4), the embedding (5), the identities "
          "(8), KC = A′ + αe₁₁ and (10), each with its check", 2),
    Stage("observability", "Observability", "designkit.observability", "report_data",
          "rank table, the singular input set, indistinguishable trajectories (Figure 1), the "
          "Gramian along the closed loop", 3),
    Stage("feedback", "The feedback law", "designkit.feedback", "report_data",
          "the law's formula, u over the plane, its GAS evidence", 5),
    Stage("observer", "The observer", "designkit.certificates", "report_data_observer",
          "K, the decay-rate LMIs, the infeasibility certificate at the singular input", 6),
    Stage("local_stability", "Local stability at the target", "designkit.certificates",
          "report_data_local", "the Jacobian of (8) at P*, its eigenvalues, Section 3.1", 6),
    Stage("lyapunov", "The Lyapunov certificate", "designkit.certificates", "report_data_lyapunov",
          "V for (9), the levels, m and G, re-verified", 6),
    Stage("semiglobal", "Theorem 2: the semi-global α₀", "designkit.certificates.semiglobal",
          "report_data", "R, τ, m, G and the certified α₀, validated by Monte Carlo", 7),
    Stage("simulations", "The paper's Figure 2, reproduced", "designkit.simulation", "report_data",
          "α = 30 and α = 0.5 from (x, y, θ) = (3, 5, π/4), ẑ(0) = (−7, 5, 4)", 4),
)

#: Sections whose results Theorem 2's certificate rests on.  ``verified`` needs each of them to
#: have status "ok"; the simulations and the observability diagnostics illustrate the theorem
#: (their claims are shown, but do not gate the verdict).
REQUIRED_SECTIONS: tuple[str, ...] = (
    "problem", "embedding", "feedback", "observer", "local_stability", "lyapunov", "semiglobal",
)

REQUIRED_RULE = (
    "A claim is required when it is one of the paper's claims checked in proofs/ or a claim "
    "returned by one of the sections Theorem 2's certificate rests on ("
    + ", ".join(REQUIRED_SECTIONS)
    + "). The report is verified only when every required claim has status PASS and every one "
    "of those sections was built and ran (status ok). Claims of the other sections "
    "(observability diagnostics, simulations) are listed but do not gate the verdict."
)


def claim_is_required(sources: tuple[str, ...] | list[str]) -> bool:
    """Whether a claim reported by ``sources`` (``"proofs"`` or section keys) is required."""
    return any(s == "proofs" or s in REQUIRED_SECTIONS for s in sources)


# ---------------------------------------------------------------------------------------------
# calling a stage
# ---------------------------------------------------------------------------------------------


def _lookup(module: str, function: str) -> tuple[Callable[..., Any] | None, str]:
    """The stage function, or (None, why it is not built)."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (module == exc.name or module.startswith(exc.name + ".")):
            return None, f"module {module} does not exist yet"
        raise
    fn = getattr(mod, function, None)
    if fn is None or not callable(fn):
        return None, f"{module} has no function {function} yet"
    return fn, ""


def call_with(fn: Callable[..., Any], context: dict[str, Any]) -> Any:
    """Call ``fn`` with the entries of ``context`` that its signature names.

    Parameters named ``problem``/``law`` may be positional; everything is passed by keyword.
    A required parameter that the context cannot supply is a ``TypeError``.
    """
    sig = inspect.signature(fn)
    kwargs: dict[str, Any] = {}
    args: list[Any] = []
    for name, p in sig.parameters.items():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if name in context:
            if p.kind == p.POSITIONAL_ONLY:
                args.append(context[name])
            else:
                kwargs[name] = context[name]
        elif p.default is p.empty:
            raise TypeError(f"{fn.__module__}.{fn.__qualname__} needs an argument {name!r} "
                            f"that the report does not supply (it supplies {sorted(context)})")
    return fn(*args, **kwargs)


@dataclass
class StageRun:
    """A stage's SectionResult (real, or the report's not built/failed stand-in) and its timing."""

    stage: Stage
    section: SectionResult
    duration_s: float
    traceback: str = ""


def run_stage(stage: Stage, context: dict[str, Any]) -> StageRun:
    """Run one stage under the failure rules of the module docstring."""
    t0 = time.perf_counter()
    try:
        fn, why = _lookup(stage.module, stage.function)
    except Exception as exc:  # importing the stage's module itself fails
        return StageRun(stage, SectionResult(
            key=stage.key, title=stage.title, status="failed",
            message=f"importing {stage.module} failed: {type(exc).__name__}: {exc}"),
            time.perf_counter() - t0, traceback.format_exc())
    if fn is None:
        return StageRun(stage, SectionResult(
            key=stage.key, title=stage.title, status="not built",
            message=f"not built yet: {why} (issue {stage.issue}; expected {stage.entry_point}, "
                    f"to show {stage.shows})."), time.perf_counter() - t0)
    try:
        res = call_with(fn, context)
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
    if res.status not in ("ok", "failed", "not built"):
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
    stop the others: it becomes a NOT VERIFIED claim with the error as evidence.
    """
    import pkgutil

    import proofs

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
    """A claim with every source that reported it (``"proofs"`` or section keys)."""

    claim: ClaimResult
    sources: list[str] = field(default_factory=list)
    disagreement: str = ""

    @property
    def required(self) -> bool:
        return claim_is_required(self.sources)

    def to_dict(self) -> dict[str, Any]:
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
