"""Run every stage of the pipeline and write the certificate report.

``build_report`` resolves the inputs (problem, law, α), runs the stages of
:data:`designkit.report.stages.STAGES` and the paper's claims of ``proofs/``, merges the claims,
decides the verdict (see :data:`designkit.report.stages.REQUIRED_RULE`) and writes

* ``DIR/report.html`` — one self-contained page (inline CSS, MathML, inline SVG; no script, no
  network),
* ``DIR/certificate.json`` — the same results as deterministic data,
* ``DIR/figures/<section>__<name>.svg`` and ``.png`` — each figure as its own files,
* ``DIR/timings.json`` — wall-clock time per stage (kept out of the certificate, which must not
  change between identical runs).

Nothing is cached across runs unless ``cache_dir`` is given; then each stage's rendered result
is stored as JSON under a key made of the inputs and a hash of the designkit and proofs sources,
so any code change invalidates it.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime as _dt
import hashlib
import hmac
import json
import math
import multiprocessing as mp
import os
import secrets
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import designkit
import proofs
from designkit.certificates.general import (
    general_design_verdict,
    recheck_observer_record,
    theorem2_applicability,
    with_region_certificate,
)
from designkit.claims import ClaimResult
from designkit.observers.design import ObserverDesign, design_observer
from designkit.report.context import ReportContext
from designkit.report.definitions import definitions, lyapunov_formula, z_target_note
from designkit.report.figures import RenderedFigure, file_stem, render_figure
from designkit.report.inputs import (
    AlphaChoice,
    designed_alpha,
    resolve_alpha,
    resolve_design_law,
    resolve_law,
    resolve_problem,
)
from designkit.report.jsonout import canonical, dumps, versions
from designkit.report.mathml import math_block, to_mathml
from designkit.report.render import render_html
from designkit.report.sections import switching
from designkit.report.sections.embedding import is_drone
from designkit.report.sections.observer_design import observer_record
from designkit.report.sections.sweep_picture import check_store
from designkit.report.stages import (
    REQUIRED_RULE,
    REQUIRED_SECTIONS,
    STAGES,
    MergedClaim,
    Stage,
    merge_claims,
    run_paper_claims,
    run_stage,
)
from designkit.sections import SectionResult

__all__ = ["RenderedSection", "ReportResult", "ProgressHooks", "build_report", "design_block",
           "paper_design_fields", "designed_design_block", "DESIGN_CLAIM_SECTIONS", "CLAIMS_KEY"]

CLAIMS_KEY = "claims"
SCHEMA_VERSION = 1


class _AnyFamily:
    """A stand-in design with a family: lets a bad --alpha (≤ 0, NaN) fail before the designs run."""

    status = "certified"
    family = {"alpha_default": 1.0}
    family_reason = ""


@dataclass
class ProgressHooks:
    """Callbacks for a progress display: ``start(key, title)`` and ``done(key, status, seconds)``."""

    start: Callable[[str, str], None] = lambda key, title: None
    done: Callable[[str, str, float], None] = lambda key, status, seconds: None
    claim: Callable[[str, int, int], None] = lambda name, i, n: None


@dataclass
class RenderedSection:
    """A stage's result made ready for the page and the JSON: figures and formulas rendered.

    Parameters
    ----------
    key, title, status, message, text : str
        As in :class:`~designkit.sections.SectionResult`.
    data : dict
        The section's data, JSON-ready.
    claims : list of ClaimResult
        The section's claims.
    figures : list of RenderedFigure
        Its figures, rendered.
    math : list of (str, str)
        Its formulas as (label, MathML block).
    entry_point : str
        The dotted name of the section function.
    duration_s : float
        Its wall-clock time.
    required : bool
        Whether it gates the verdict.
    cached : bool, optional
        Whether it came from the cache.
    notes : list of str, optional
        What could not be rendered, and tracebacks.
    """

    key: str
    title: str
    status: str
    message: str
    text: str
    data: dict[str, Any]
    claims: list[ClaimResult]
    figures: list[RenderedFigure]
    math: list[tuple[str, str]]
    entry_point: str
    duration_s: float
    required: bool
    cached: bool = False
    notes: list[str] = field(default_factory=list)

    # -- cache round trip (JSON, no pickle) --------------------------------------------------
    def to_cache(self) -> dict[str, Any]:
        """This section as JSON for the cache.

        Returns
        -------
        dict
            JSON-ready; figures' PNG as base64.
        """
        return {
            "key": self.key, "title": self.title, "status": self.status, "message": self.message,
            "text": self.text, "data": self.data, "entry_point": self.entry_point,
            "duration_s": self.duration_s, "notes": self.notes,
            "claims": [_claim_to_cache(c) for c in self.claims],
            "figures": [{"name": f.name, "svg": f.svg, "inline": f.inline,
                         "png": base64.b64encode(f.png).decode("ascii"),
                         "width_pt": f.width_pt, "height_pt": f.height_pt} for f in self.figures],
            "math": [list(m) for m in self.math],
        }

    @staticmethod
    def from_cache(d: dict[str, Any], required: bool) -> RenderedSection:
        """A section back from what :meth:`to_cache` stored.

        Parameters
        ----------
        d : dict
            The cached JSON.
        required : bool
            Whether the section gates the verdict.

        Returns
        -------
        RenderedSection
            Marked ``cached``.
        """
        return RenderedSection(
            key=d["key"], title=d["title"], status=d["status"], message=d["message"], text=d["text"],
            data=d["data"], entry_point=d["entry_point"], duration_s=float(d["duration_s"]),
            notes=list(d.get("notes", [])), required=required, cached=True,
            claims=[_claim_from_cache(c) for c in d["claims"]],
            figures=[RenderedFigure(name=f["name"], svg=f["svg"], inline=f["inline"],
                                    png=base64.b64decode(f["png"]), width_pt=f["width_pt"],
                                    height_pt=f["height_pt"]) for f in d["figures"]],
            math=[(m[0], m[1]) for m in d["math"]],
        )


def _claim_to_cache(c: ClaimResult) -> dict[str, Any]:
    m = c.margin
    return {"id": c.id, "statement": c.statement, "method": c.method, "status": c.status,
            "evidence": canonical(c.evidence, drop_timings=False), "section": c.section,
            "duration_s": c.duration_s,
            "margin": None if m is None else (repr(m) if not math.isfinite(m) else m)}


def _claim_from_cache(d: dict[str, Any]) -> ClaimResult:
    m = d["margin"]
    margin = None if m is None else (float(m) if isinstance(m, str) else m)
    return ClaimResult(id=d["id"], statement=d["statement"], method=d["method"], status=d["status"],
                       evidence=d["evidence"], margin=margin, section=d["section"],
                       duration_s=d["duration_s"])


@dataclass
class ReportResult:
    """What ``build_report`` produced.

    Parameters
    ----------
    out_dir, html_path, json_path : Path
        The output directory, ``report.html`` and ``certificate.json``.
    verified : bool
        The verdict (:data:`~designkit.report.stages.REQUIRED_RULE`).
    sections : list of RenderedSection
        The sections, in stage order.
    claims : list of MergedClaim
        The merged claims.
    alpha : AlphaChoice
        The report's α and why.
    certificate : dict
        ``certificate.json`` as loaded back.
    timings : dict
        Wall-clock seconds per stage.
    design_certified : bool
        The verdict on the design (``certificate.json``'s ``design.certified``).
    """

    out_dir: Path
    html_path: Path
    json_path: Path
    verified: bool
    sections: list[RenderedSection]
    claims: list[MergedClaim]
    alpha: AlphaChoice
    certificate: dict[str, Any]
    timings: dict[str, float]
    design_certified: bool = False

    @property
    def exit_code(self) -> int:
        """0 when the design is certified and every required claim holds, 1 otherwise (bad
        input never gets this far: it raises ValueError)."""
        return 0 if (self.verified and self.design_certified) else 1


def design_block(sections: list[Any]) -> dict[str, Any]:
    """``certificate.json``'s ``design``: the semiglobal section's verdict on the design.

    Parameters
    ----------
    sections : list
        The report's sections (their ``key``, ``status`` and ``data``).

    Returns
    -------
    dict
        The section's ``data["design"]`` when it ran, else ``{"certified": False, "message":
        why there is no verdict}`` (a design without a verdict is not certified).
    """
    sg = next((s for s in sections if s.key == "semiglobal"), None)
    if sg is None:
        return {"certified": False, "message": "no semiglobal section: no verdict on the design"}
    d = (sg.data or {}).get("design")
    if sg.status != "ok" or not isinstance(d, dict) or "certified" not in d:
        msg = (d or {}).get("message") if isinstance(d, dict) else None
        return {"certified": False, "message": msg or f"the semiglobal section is {sg.status}: "
                f"{sg.message or 'no design verdict'}"}
    return dict(d)


#: the sections whose claims a design verdict rests on (``design.claims``)
DESIGN_CLAIM_SECTIONS = ("feedback", "observer", "local_stability", "lyapunov", "semiglobal")


def _design_claims(merged: list[MergedClaim]) -> list[dict[str, Any]]:
    return [{"id": mc.claim.id, "status": mc.claim.status} for mc in merged
            if any(src in DESIGN_CLAIM_SECTIONS for src in mc.sources)]


def _smoothness(law: Any) -> str:
    return "C^inf" if math.isinf(law.smoothness) else f"C^{int(law.smoothness)}"


def paper_design_fields(design: dict[str, Any], ctx: ReportContext, sections: list[Any],
                        merged: list[MergedClaim]) -> dict[str, Any]:
    """The drone's ``design`` (issue 14's verdict) with the fields every problem's design has.

    Adds to ``observer``: ``status`` ("certified" when identity (10) — ‖ε‖ non-increasing for every
    u, P = I — re-verified in the observer section), ``K`` = K(α) at u* (n × p), ``P`` = I,
    ``decay_rate`` (the LMI-certified rate at u*) and ``dual_verified`` (None: nothing is
    infeasible); ``law`` becomes ``{"name", "smoothness", "certified_region"}``; ``claims`` lists the
    claims of the design's sections with their status.  Nothing else changes.

    Parameters
    ----------
    design : dict
        :func:`design_block` of the drone's sections.
    ctx : ReportContext
        The report's context (the paper's observer at α).
    sections : list
        The report's sections.
    merged : list of MergedClaim
        The report's claims.

    Returns
    -------
    dict
        The design with the added fields.
    """
    d = dict(design)
    by_key = {s.key: s for s in sections}
    obs_sec = by_key.get("observer")
    odata = (obs_sec.data or {}) if obs_sec is not None else {}
    ident_ok = bool(obs_sec is not None and obs_sec.status == "ok")
    rate = (odata.get("decay_rate") or {}).get("decay_rate")
    obs = dict(d.get("observer") or {})
    if ctx.observer is not None and ctx.alpha is not None:
        obs.update(status="certified" if ident_ok else "not certified",
                   K=np.asarray(ctx.observer.at(ctx.alpha)).tolist(),
                   P=np.eye(ctx.problem.system.n).tolist(), decay_rate=rate, dual_verified=None)
    d["observer"] = obs
    fb = by_key.get("feedback")
    gas = ((fb.data or {}).get("gas") or {}) if fb is not None else {}
    law = ctx.law
    d["law"] = {"name": None if law is None else law.name,
                "smoothness": None if law is None else _smoothness(law),
                "certified_region": ({"kind": "global", "statement": "the whole plane: the "
                                      "half-plane Lyapunov/LaSalle certificate of (9)"}
                                     if gas.get("ok") and gas.get("region") == "global" else None)}
    d["claims"] = _design_claims(merged)
    return d


def designed_design_block(ctx: ReportContext, sections: list[Any],
                          merged: list[MergedClaim]) -> dict[str, Any]:
    """``certificate.json``'s ``design`` for a problem other than the drone.

    Read from the sections' results (the observer record re-checked by the observer section, the
    law's certificate re-verified by the Lyapunov section, the coupled loop's local stability)
    and decided by :func:`designkit.certificates.general.general_design_verdict`.

    Parameters
    ----------
    ctx : ReportContext
        The report's context (problem, law, designed observer).
    sections : list
        The report's sections.
    merged : list of MergedClaim
        The report's claims.

    Returns
    -------
    dict
        The design (keys of :func:`~designkit.certificates.general.general_design_verdict`).
    """
    by_key = {s.key: s for s in sections}
    prob = ctx.problem
    obs_sec = by_key.get("observer")
    record = ((obs_sec.data or {}).get("record") if obs_sec is not None else None)
    if not isinstance(record, dict) and ctx.observer_design is not None:
        record = observer_record(ctx.observer_design, prob)
    record = dict(record or {"kind": None, "status": "failed", "K": None, "P": None, "gamma": None,
                             "decay_rate": None, "dual_verified": None, "verified": False,
                             "message": "no observer design"})
    if obs_sec is not None and obs_sec.status != "ok":
        record["verified"] = bool(record.get("verified")) and record.get("status") != "certified"
    fam = None if ctx.family is None or ctx.observer_design is None else ctx.observer_design.family
    if fam is not None and ctx.alpha is not None and record.get("status") == "certified":
        record = _family_record(ctx, fam, record)
    ly = by_key.get("lyapunov")
    ldata = (ly.data or {}) if ly is not None else {}
    law = ctx.law
    law_d = {"name": None if law is None else law.name,
             "smoothness": None if law is None else _smoothness(law),
             "certified_region": ldata.get("certified_region"),
             "verified": bool(ly is not None and ly.status == "ok" and ldata.get("verified")),
             "message": (ctx.unavailable.get("law") if law is None else
                         ((ly.message or str((ldata.get("certified_region") or {}).get("statement", "")))
                          if ly is not None else "no Lyapunov section"))}
    loc = by_key.get("local_stability")
    lo = (loc.data or {}) if loc is not None else {}
    local = {"ok": bool(loc is not None and loc.status == "ok" and lo.get("verified")),
             "kind": lo.get("kind"), "rate": lo.get("rate"),
             "message": (lo.get("message") or (loc.message if loc is not None else "")) or ""}
    if loc is not None and loc.status != "ok":
        local["message"] = loc.message or local["message"]
    sg = by_key.get("semiglobal")
    t2 = (sg.data or {}).get("theorem2") if sg is not None else None
    if not (isinstance(t2, dict) and "applies" in t2):
        od = ctx.observer_design
        t2 = (theorem2_applicability(prob, ctx.family, fam["P"], gamma0=float(fam["gamma0"]))
              if fam is not None else
              theorem2_applicability(prob, ctx.observer, None if od is None else od.P,
                                     family_reason=None if od is None else od.family_reason))
    else:
        t2 = dict(t2)
        if sg is not None and sg.status != "ok":
            t2["verified"] = False
    return general_design_verdict(prob, observer=record, law=law_d, local=local,
                                  claims=_design_claims(merged), theorem2=t2, alpha=ctx.alpha)


def _family_record(ctx: ReportContext, fam: dict[str, Any], record: dict[str, Any]) -> dict[str, Any]:
    """The observer record of a family's member K(α), re-checked outside the solver.

    K = K(α) = K₀ + αK₁, P the family's and γ = γ₀ + 2αν (PK₁ = νC'), re-checked by
    :func:`designkit.certificates.general.recheck_observer_record` from these numbers alone (the
    LMI at both bounds and on a u grid, A + u*B − K(α)C Hurwitz by numpy and exactly); the fixed
    gain's record (the design's K) is kept under ``fixed_gain``.
    """
    s = ctx.problem.system
    K = np.asarray(ctx.observer.at(ctx.alpha), float)
    P = np.asarray(fam["P"], float)
    PK1 = P @ np.asarray(fam["K1"], float)
    nu = float((s.C @ PK1)[0, 0] / (s.C @ s.C.T)[0, 0]) if s.p == 1 else 1.0
    gamma = float(fam["gamma0"]) + 2.0 * float(ctx.alpha) * nu
    chk = recheck_observer_record(s, ctx.problem.u_target,
                                  {"status": "certified", "K": K.tolist(), "P": P.tolist(), "gamma": gamma})
    return {"kind": "family", "status": "certified", "K": K.tolist(), "P": P.tolist(), "gamma": gamma,
            "decay_rate": chk.get("decay_rate_spectral"), "dual_verified": None,
            "verified": bool(chk.get("verified")),
            "message": chk.get("message") or (
                f"K(α) = K₀ + αK₁ at α = {ctx.alpha:g}: ‖ε‖_P non-increasing on the input range "
                f"(γ = γ₀ + 2αν = {gamma:.6g}), A + u*B − K(α)C Hurwitz (spectral decay rate "
                f"{chk.get('decay_rate_spectral', float('nan')):.6g})"),
            "family": {"K0": np.asarray(fam["K0"]).tolist(), "K1": np.asarray(fam["K1"]).tolist(),
                       "gamma0": float(fam["gamma0"]), "alpha_default": float(fam["alpha_default"]),
                       "structure": fam.get("structure")},
            "recheck": chk, "fixed_gain": record}


# ---------------------------------------------------------------------------------------------


def _render_math(section: SectionResult) -> tuple[list[tuple[str, str]], list[str]]:
    """Section formulas → MathML blocks; unparseable ones are reported in notes."""
    out: list[tuple[str, str]] = []
    notes: list[str] = []
    for name, value in (section.math or {}).items():
        if isinstance(value, str) and value.lstrip().startswith("<math"):
            out.append((str(name), value))
            continue
        try:
            out.append((str(name), math_block(to_mathml(value))))
        except Exception as exc:
            notes.append(f"formula {name!r} could not be printed as MathML ({type(exc).__name__}: "
                         f"{exc}); shown as text: {value}")
    return out, notes


def render_section(stage: Stage, section: SectionResult, duration_s: float) -> RenderedSection:
    """Render the figures and formulas of a stage's SectionResult.

    Parameters
    ----------
    stage : Stage
        The stage that produced it.
    section : SectionResult
        Its result.
    duration_s : float
        Its wall-clock time.

    Returns
    -------
    RenderedSection
        Figures as SVG/PNG, formulas as MathML, data made JSON-ready; problems in ``notes``.
    """
    figs: list[RenderedFigure] = []
    notes: list[str] = []
    for name, fig in (section.figures or {}).items():
        try:
            figs.append(render_figure(str(name), fig, key=stage.key))
        except Exception as exc:
            notes.append(f"figure {name!r} could not be rendered: {type(exc).__name__}: {exc}")
    math_blocks, math_notes = _render_math(section)
    notes.extend(math_notes)
    try:
        data = canonical(section.data or {}, drop_timings=False)
    except Exception as exc:  # canonical() converts anything; this is belt and braces
        data = {}
        notes.append(f"data could not be converted to JSON: {exc}")
    return RenderedSection(
        key=stage.key, title=section.title or stage.title, status=section.status,
        message=section.message or "", text=section.text or "", data=data,
        claims=list(section.claims or []), figures=figs, math=math_blocks,
        entry_point=stage.entry_point, duration_s=duration_s,
        required=stage.key in REQUIRED_SECTIONS, notes=notes,
    )


def source_hash() -> str:
    """sha256 over the source files of designkit and proofs (the cache's code fingerprint).

    Returns
    -------
    str
        The hex digest over every ``.py``, ``.json``, ``.toml`` and ``.html`` file, path included.
    """
    h = hashlib.sha256()
    for pkg in (designkit, proofs):
        root = Path(pkg.__file__).parent
        for p in sorted(root.rglob("*")):
            if p.suffix in (".py", ".json", ".toml", ".html") and "__pycache__" not in p.parts:
                h.update(str(p.relative_to(root)).encode())
                h.update(p.read_bytes())
    return h.hexdigest()


def cache_key_file() -> Path:
    """Where the report cache's HMAC key lives: outside every cache directory.

    ``$DESIGNKIT_CACHE_KEY_FILE`` when set, else ``$XDG_CONFIG_HOME/designkit/cache.key``
    (``~/.config/designkit/cache.key``).  Created on first use with 32 random bytes, mode 0600.

    Returns
    -------
    Path
        The key file.
    """
    env = os.environ.get("DESIGNKIT_CACHE_KEY_FILE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "designkit" / "cache.key"


def _cache_key() -> bytes | None:
    """The HMAC key (created if absent); None when it cannot be read or created."""
    p = cache_key_file()
    try:
        if not p.is_file():
            p.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "wb") as fh:
                fh.write(secrets.token_bytes(32))
        key = p.read_bytes()
    except OSError:
        return None
    return key if len(key) >= 16 else None


class _Cache:
    """Per-stage JSON cache in a directory, keyed by a hash of the inputs and the source code.

    Every entry carries an HMAC-SHA256 of its content under a key kept outside the cache
    (:func:`cache_key_file`): an entry edited by hand (a forged α₀), truncated, malformed or written
    under another key is a cache miss, never believed.  Without a usable key the cache is off
    (``enabled`` False) and every stage runs.
    """

    def __init__(self, root: Path | None, inputs: dict[str, Any]) -> None:
        self.root = root
        self.inputs = inputs
        self._src = source_hash() if root is not None else ""
        self._key = _cache_key() if root is not None else None
        if root is not None:
            root.mkdir(parents=True, exist_ok=True)

    @property
    def enabled(self) -> bool:
        """Whether entries are read and written (a directory and an HMAC key)."""
        return self.root is not None and self._key is not None

    def _path(self, key: str) -> Path:
        assert self.root is not None
        blob = json.dumps({"stage": key, "inputs": self.inputs, "source": self._src}, sort_keys=True)
        return self.root / f"{key}-{hashlib.sha256(blob.encode()).hexdigest()[:24]}.json"

    def _mac(self, stage: str, payload: str) -> str:
        assert self._key is not None
        msg = json.dumps({"stage": stage, "inputs": self.inputs, "source": self._src}, sort_keys=True)
        return hmac.new(self._key, (msg + "\n" + payload).encode(), hashlib.sha256).hexdigest()

    def get(self, key: str) -> dict[str, Any] | None:
        if not self.enabled:
            return None
        p = self._path(key)
        try:
            if not p.is_file() or p.stat().st_size > 200_000_000:
                return None
            entry = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            return None
        if not (isinstance(entry, dict) and isinstance(entry.get("mac"), str)
                and isinstance(entry.get("payload"), str)):
            return None
        if not hmac.compare_digest(entry["mac"], self._mac(key, entry["payload"])):
            return None
        try:
            value = json.loads(entry["payload"])
        except (ValueError, RecursionError):
            return None
        return value if isinstance(value, dict) else None

    def put(self, key: str, value: dict[str, Any]) -> None:
        if not self.enabled:
            return
        p = self._path(key)
        payload = json.dumps(value, sort_keys=True)
        tmp = p.with_suffix(".tmp")
        tmp.write_text(json.dumps({"mac": self._mac(key, payload), "payload": payload}), encoding="utf-8")
        tmp.replace(p)


def _claims_job() -> list[dict[str, Any]]:
    """Run the paper's claims (in the worker process) and return them as plain data."""
    return [_claim_to_cache(c) for c in run_paper_claims()]


def _start_claims_worker() -> tuple[Any, Any] | None:
    """Start ``_claims_job`` in a fresh (spawned) process; None where unavailable or unwanted.

    A spawned interpreter, not a fork: a forked child inherits this process's BLAS thread state,
    which made last-digit differences in optimizer-based claims between identical runs; a fresh
    interpreter computes exactly what a serial run in a new process computes.
    ``DESIGNKIT_REPORT_JOBS=1`` (or a single usable core) keeps everything in this process.
    """
    if os.environ.get("DESIGNKIT_REPORT_JOBS", "").strip() == "1":
        return None
    try:
        ncpu = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        ncpu = os.cpu_count() or 1
    if ncpu < 2:
        return None
    try:
        ex = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn"))
        return ex, ex.submit(_claims_job)
    except Exception:  # pragma: no cover - no process could be started
        return None


def _section_json(s: RenderedSection) -> dict[str, Any]:
    return {
        "title": s.title,
        "status": s.status,
        "message": s.message,
        "entry_point": s.entry_point,
        "required": s.required,
        "data": s.data,
        "claims": [c.id for c in s.claims],
        "figures": [f"figures/{file_stem(s.key, f.name)}.svg" for f in s.figures],
        "notes": s.notes,
    }


def _run_stages(ctx: ReportContext, store: _Cache, hooks: ProgressHooks,
                timings: dict[str, float]) -> list[RenderedSection]:
    """Run (or take from the cache) every stage of :data:`STAGES`, in order."""
    sections: list[RenderedSection] = []
    for stage in STAGES:
        hooks.start(stage.key, stage.title)
        hit = store.get(stage.key)
        rs = None
        if hit is not None:
            try:
                rs = RenderedSection.from_cache(hit, stage.key in REQUIRED_SECTIONS)
            except (KeyError, TypeError, ValueError, IndexError):  # a malformed entry is a miss
                rs = None
            if rs is not None and rs.key != stage.key:
                rs = None
        if rs is None:
            run = run_stage(stage, ctx)
            rs = render_section(stage, run.section, run.duration_s)
            if run.traceback:
                rs.notes.append("traceback (last lines): "
                                + " | ".join(run.traceback.strip().splitlines()[-3:]))
            if rs.status == "ok":
                store.put(stage.key, rs.to_cache())
        sections.append(rs)
        timings[stage.key] = rs.duration_s
        hooks.done(stage.key, rs.status + (" (cached)" if rs.cached else ""), rs.duration_s)
    return sections


def build_report(
    problem: str = "drone",
    law: str | None = None,
    alpha: float | None = None,
    out: str | Path = "report",
    quick: bool = False,
    cache: str | Path | None = None,
    hooks: ProgressHooks | None = None,
    generated_at: str | None = None,
    jobs: int | None = 1,
    sweep: str | Path | None = None,
) -> ReportResult:
    """Run the pipeline on ``problem`` with ``law`` and ``alpha`` and write the report to ``out``.

    ``jobs``: 1 runs everything in this process; 2 (or None: as many as there are usable cores,
    at most 2) runs the paper's claims in a spawned worker process beside the stages.  A spawned
    worker re-imports the ``__main__`` module, so a script calling ``build_report(jobs=2)`` must
    guard it with ``if __name__ == "__main__":`` (the ``designkit`` command does).

    Raises ``ValueError`` (one-line message) on bad input: unknown problem or missing file, bad
    law name or file, α ≤ 0, an output path that is not a directory.

    Parameters
    ----------
    problem : str
        ``--problem``: ``"drone"`` or a TOML file.
    law : str or None
        ``--law`` (None: the recommended law).
    alpha : float or None
        ``--alpha`` (None: the observer certificates' recommendation).
    out : str or Path
        The output directory.
    quick : bool
        Quick mode (coarser, a smoke run).
    cache : str, Path or None
        A directory to cache ok sections in, keyed by inputs and source hash.
    hooks : ProgressHooks or None
        Progress callbacks.
    generated_at : str or None
        The timestamp to write (default: now, UTC).
    jobs : int or None
        See above.
    sweep : str, Path or None
        ``--sweep``: a sweep store whose (α, ψ) heat maps the semiglobal section shows
        (:mod:`designkit.report.sections.sweep_picture`; re-checked against the problem, law and
        observer first: a store of another loop is a ValueError).

    Returns
    -------
    ReportResult
        Paths, verdict, sections, claims, the certificate and the timings.

    Raises
    ------
    ValueError
        On bad input, with a one-line message.
    """
    hooks = hooks or ProgressHooks()
    t_all = time.perf_counter()
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"--out {out_dir} exists and is not a directory")
    if cache is not None and Path(cache).exists() and not Path(cache).is_dir():
        raise ValueError(f"--cache {cache} exists and is not a directory")
    hooks.start("inputs", "Resolving problem, law and α")
    t0 = time.perf_counter()
    prob = resolve_problem(problem)
    designed = not is_drone(prob)
    obs_design: ObserverDesign | None = None
    why_law: str | None = None
    if designed:  # any other problem: the law designed for it and the observer designed by LMI
        if alpha is not None:  # a bad --alpha fails before the designs run
            designed_alpha(prob, alpha, _AnyFamily)
        the_law, law_source, why_law = resolve_design_law(law, prob)
    else:
        the_law, law_source = resolve_law(law, prob)
        alpha_choice = resolve_alpha(prob, alpha)
    for name, d in (("--out", out_dir), ("--cache", None if cache is None else Path(cache))):
        if d is None:
            continue
        try:  # fail before minutes of computing, not after
            d.mkdir(parents=True, exist_ok=True)
            probe = d / ".designkit-write-probe"
            probe.write_text("")
            probe.unlink()
        except OSError as exc:
            raise ValueError(f"{name} {d} is not a writable directory: {exc.strerror or exc}") from None

    if designed:
        obs_design = design_observer(prob)
        # α tunes the design's gain family (default its alpha_default); a fixed gain has none
        alpha_choice = designed_alpha(prob, alpha, obs_design)
        if the_law is not None:  # the law's region for (9), proved here and re-proved by a section
            the_law = with_region_certificate(prob, the_law)
    timings: dict[str, float] = {"inputs": time.perf_counter() - t0}
    hooks.done("inputs", "ok", timings["inputs"])

    inputs = {"problem": canonical(prob.to_dict()),
              "law": None if the_law is None else canonical(the_law.to_dict()),
              "alpha": alpha_choice.value, "quick": bool(quick)}
    cache_dir = Path(cache) if cache is not None else None
    if obs_design is not None:
        inputs["observer"] = canonical(obs_design.to_dict())
        ctx = ReportContext.designed(prob, the_law, obs_design, quick=bool(quick), cache_dir=cache_dir,
                                     unavailable={"law": why_law} if why_law else None,
                                     alpha=alpha_choice.value)
    else:
        ctx = ReportContext.paper(prob, the_law, alpha_choice.value, quick=bool(quick),
                                  cache_dir=cache_dir)
    if sweep is not None:  # before minutes of computing; its picture changes with its done flags
        inputs["sweep"] = check_store(sweep, prob, ctx.law, ctx.observer)["fingerprint"]
        ctx = dataclasses.replace(ctx, sweep_store=Path(sweep))
    store = _Cache(cache_dir, inputs)

    t_claims0 = time.perf_counter()
    claims_worker = (None if jobs == 1 or designed or store.get(CLAIMS_KEY) is not None
                     else _start_claims_worker())
    if claims_worker is not None:
        hooks.start(CLAIMS_KEY, "The paper's claims (proofs/), in a worker process")

    try:
        sections = _run_stages(ctx, store, hooks, timings)
    except BaseException:  # interrupted: do not leave the claims worker behind
        if claims_worker is not None:
            claims_worker[0].shutdown(wait=False, cancel_futures=True)
        raise

    # the paper's claims (proofs/): mostly sympy-bound, so they run beside the stages in a
    # worker process when there is a second core (the stages keep the simulation engine here);
    # they are claims about the drone, so another problem's report does not run them
    if designed:
        paper, claims_worker = [], None
        timings[CLAIMS_KEY] = 0.0
    paper_done = designed
    if claims_worker is None and not paper_done:
        hooks.start(CLAIMS_KEY, "The paper's claims (proofs/)")
    t0 = time.perf_counter()
    hit = None if paper_done else store.get(CLAIMS_KEY)
    paper = [] if paper_done else None
    if hit is not None:
        try:
            paper = [_claim_from_cache(c) for c in hit["claims"]]
        except (KeyError, TypeError, ValueError):  # a malformed entry is a miss
            paper = None
    if paper is None:
        if claims_worker is not None:
            try:
                paper = [_claim_from_cache(c) for c in claims_worker[1].result()]
            except Exception as exc:  # a crashed worker: run them here instead
                hooks.done(CLAIMS_KEY, f"worker failed ({type(exc).__name__}); rerunning", 0.0)
                hooks.start(CLAIMS_KEY, "The paper's claims (proofs/)")
            finally:
                claims_worker[0].shutdown(wait=True)
        if paper is None:
            paper = run_paper_claims(on_start=hooks.claim)
        store.put(CLAIMS_KEY, {"claims": [_claim_to_cache(c) for c in paper]})
    if not paper_done:
        timings[CLAIMS_KEY] = time.perf_counter() - (t_claims0 if claims_worker is not None else t0)
        timings["claims_in_worker_process"] = 1.0 if claims_worker is not None else 0.0
        n_fail = sum(c.status != "PASS" for c in paper)
        hooks.done(CLAIMS_KEY, "ok" if n_fail == 0 else f"{n_fail} not passed", timings[CLAIMS_KEY])

    merged = merge_claims([("proofs", paper)] + [(s.key, s.claims) for s in sections])
    required_claims = [c for c in merged if c.required]
    sections_ok = {s.key: s.status in ("ok", "not applicable") for s in sections if s.required}
    verified = (bool(required_claims) and all(c.claim.status == "PASS" for c in required_claims)
                and all(sections_ok.values()))
    reasons: list[str] = []
    if not required_claims:
        reasons.append("no required claim was checked")
    for c in required_claims:
        if c.claim.status != "PASS":
            reasons.append(f"required claim {c.claim.id}: {c.claim.status}")
    for key, ok in sections_ok.items():
        if not ok:
            st = next(s for s in sections if s.key == key)
            reasons.append(f"required section {key}: {st.status}")

    sw = next((s for s in sections if s.key == "switching" and s.status == "ok"
               and (s.data.get("design") or {}).get("kind") == "switching"), None)
    if sw is not None:  # the switching design is this problem's design (section 'switching')
        design = switching.design_block(sw.data, sw.claims)
        if alpha_choice.value is None:  # the α line must name the design the report ships
            alpha_choice = AlphaChoice(None, "not applicable", (
                "no α: this problem's design is the switching loop of section 'switching' (the "
                "dissipative observer L(u), certified for every u, and a switching feedback), not a "
                "gain family K(α)"))
    elif designed:
        design = designed_design_block(ctx, sections, merged)
    else:
        design = paper_design_fields(design_block(sections), ctx, sections, merged)
    design_ok = bool(design.get("certified") is True)

    hooks.start("write", "Writing report.html, certificate.json, figures/")
    t0 = time.perf_counter()
    gen = generated_at or _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()
    cert: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "generated_at": gen,
        "inputs": {
            "problem": str(problem), "law": law or "recommended", "law_source": law_source,
            "alpha": alpha_choice.to_dict(), "quick": bool(quick),
        },
        "alpha": alpha_choice.value,
        "law": None if the_law is None else canonical(the_law.to_dict()),
        CLAIMS_KEY: [c.to_dict() for c in merged],
        "required": {"rule": REQUIRED_RULE, "sections": list(REQUIRED_SECTIONS),
                     "claims": [c.claim.id for c in required_claims]},
        "design": design,
        "verified": verified,
        "not_verified_because": reasons,
        "versions": versions(),
    }
    for s in sections:
        sec = _section_json(s)
        if s.key == "problem":
            sec["input"] = canonical(prob.to_dict())
        cert[s.key] = sec
    if designed:
        cert["paper_claims"] = ("not applicable: the paper's claims (proofs/) are about the drone; "
                                f"{prob.name!r} is another problem")
    cert_text = dumps(cert)
    cert_loaded = json.loads(cert_text)

    out_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    for old in list(fig_dir.glob("*__*.svg")) + list(fig_dir.glob("*__*.png")):
        old.unlink()  # figures of an earlier report in the same directory
    for s in sections:
        for f in s.figures:
            stem = file_stem(s.key, f.name)
            (fig_dir / f"{stem}.svg").write_text(f.svg, encoding="utf-8")
            (fig_dir / f"{stem}.png").write_bytes(f.png)
    json_path = out_dir / "certificate.json"
    json_path.write_text(cert_text, encoding="utf-8")

    defs = definitions(prob, the_law, alpha_choice.value,
                       K=None if ctx.observer is None or not designed else ctx.observer.at(1.0))
    lyap = next((s for s in sections if s.key == "lyapunov"), None)
    if lyap is not None and lyap.status == "ok":
        defs["lyapunov"] = lyapunov_formula(lyap.data.get("V"))
    timings["write"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    html = render_html(
        certificate=cert_loaded, sections=sections, claims=merged, definitions=defs,
        alpha=alpha_choice, law=the_law, law_source=law_source, problem=prob,
        target_note=z_target_note(prob), timings=timings, quick=bool(quick),
    )
    html_path = out_dir / "report.html"
    html_path.write_text(html, encoding="utf-8")
    timings["write"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    (out_dir / "timings.json").write_text(
        json.dumps({k: round(v, 3) for k, v in timings.items()}, indent=2, sort_keys=True) + "\n",
        encoding="utf-8")
    hooks.done("write", "ok", timings["write"])
    return ReportResult(out_dir=out_dir, html_path=html_path, json_path=json_path, verified=verified,
                        sections=sections, claims=merged, alpha=alpha_choice, certificate=cert_loaded,
                        timings=timings, design_certified=design_ok)
