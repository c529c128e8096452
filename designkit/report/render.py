"""The HTML page of the certificate report (jinja2 template ``templates/report.html``).

The page is self-contained: CSS inline, formulas as MathML, figures as inline SVG, no script and
no external resource, so it reads the same offline.
"""

from __future__ import annotations

import json
import math
from typing import Any

from markupsafe import Markup, escape

from designkit.report.figures import file_stem
from designkit.report.jsonout import canonical
from designkit.report.stages import REQUIRED_RULE, REQUIRED_SECTIONS

__all__ = ["render_html", "data_html", "fmt_margin"]

STATUS_CLASS = {"PASS": "pass", "FAIL": "fail", "NOT VERIFIED": "nv",
                "ok": "pass", "failed": "fail", "not built": "nv", "not applicable": "na"}


def fmt_margin(m: Any) -> str:
    """A margin for the table: ``exact``, a number with 4 significant digits, or an em dash.

    Parameters
    ----------
    m : float, str or None
        A claim's margin (``"exact"`` for exact identities).

    Returns
    -------
    str
        The text for the table.
    """
    if m is None:
        return "—"
    if isinstance(m, str):
        return m
    if isinstance(m, bool):
        return str(m)
    if isinstance(m, (int, float)):
        if math.isnan(m):
            return "nan"
        if math.isinf(m):
            return "exact" if m > 0 else "−∞"
        return f"{m:.4g}"
    return str(m)


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, (str, int, float, bool))


def _fmt_scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.6g}"
    if v is None:
        return "null"
    return str(v)


def data_html(data: dict[str, Any]) -> Markup:
    """A section's data: scalars and short numeric lists in a table, the rest as folded JSON.

    Parameters
    ----------
    data : dict
        The section's JSON-ready data.

    Returns
    -------
    Markup
        Safe HTML.
    """
    if not data:
        return Markup("")
    rows: list[str] = []
    folded: list[str] = []
    for k in sorted(data):
        v = data[k]
        if _scalar(v):
            rows.append(f"<tr><th>{escape(k)}</th><td>{escape(_fmt_scalar(v))}</td></tr>")
        elif (isinstance(v, list) and len(v) <= 12 and all(_scalar(x) for x in v)):
            rows.append(f"<tr><th>{escape(k)}</th><td>[{escape(', '.join(_fmt_scalar(x) for x in v))}]"
                        "</td></tr>")
        else:
            text = json.dumps(v, indent=1, sort_keys=True, ensure_ascii=False)
            if len(text) > 20000:
                text = text[:20000] + "\n… (truncated on the page; full data in certificate.json)"
            folded.append(f"<details><summary>{escape(k)}</summary><pre>{escape(text)}</pre></details>")
    html = ""
    if rows:
        html += '<table class="kv">' + "".join(rows) + "</table>"
    html += "".join(folded)
    return Markup(html)


def find_key(data: Any, key: str, depth: int = 3) -> Any:
    """The value of ``key`` in nested dicts, shallowest first (None when absent).

    Parameters
    ----------
    data : Any
        Nested dicts (and other values, skipped).
    key : str
        The key looked for.
    depth : int, optional
        How many levels below the top are searched.

    Returns
    -------
    Any
        The first value found, breadth first, or None.
    """
    level = [data]
    for _ in range(depth + 1):
        nxt = []
        for d in level:
            if isinstance(d, dict):
                if key in d:
                    return d[key]
                nxt.extend(v for v in d.values() if isinstance(v, dict))
        level = nxt
    return None


def _evidence_text(evidence: Any) -> str:
    """A claim's evidence as indented JSON for the page (timings dropped, floats rounded)."""
    text = json.dumps(canonical(evidence), indent=1, sort_keys=True, ensure_ascii=False)
    return text if len(text) <= 8000 else text[:8000] + "\n… (truncated; full evidence in certificate.json)"


def _env() -> Any:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("designkit.report", "templates"),
        autoescape=jinja2.select_autoescape(["html"]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["margin"] = fmt_margin
    env.filters["data_html"] = data_html
    env.filters["status_class"] = lambda s: STATUS_CLASS.get(str(s).split(" (")[0], "nv")
    env.filters["secs"] = lambda s: f"{float(s):.2f} s"
    env.filters["tojson_pretty"] = _evidence_text
    return env


def render_html(*, certificate: dict[str, Any], sections: list[Any], claims: list[Any],
                definitions: dict[str, list[tuple[str, str]]], alpha: Any, law: Any, law_source: str,
                problem: Any, target_note: str, timings: dict[str, float], quick: bool) -> str:
    """The report page as one HTML string.

    Parameters
    ----------
    certificate : dict
        The certificate as written to ``certificate.json`` (reloaded).
    sections : list of RenderedSection
        The stages' rendered sections, in order.
    claims : list of MergedClaim
        The merged claims of the summary table.
    definitions : dict
        Formulas per section key (:func:`designkit.report.definitions.definitions`).
    alpha : AlphaChoice
        The report's α and why.
    law : FeedbackLaw
        The law of the page.
    law_source : str
        Where the law came from.
    problem : Problem
        The problem.
    target_note : str
        The note on the paper's printed z* (empty for other problems).
    timings : dict
        Wall-clock seconds per stage.
    quick : bool
        Whether this is a quick report (said on the page).

    Returns
    -------
    str
        The self-contained page.
    """
    counts = {"PASS": 0, "FAIL": 0, "NOT VERIFIED": 0}
    for c in claims:
        counts[c.claim.status] = counts.get(c.claim.status, 0) + 1
    section_claims = {s.key: [c.id for c in s.claims] for s in sections}
    claim_index = {c.claim.id: c for c in claims}
    sg = certificate.get("semiglobal", {})
    alpha0 = find_key(sg.get("data", {}), "alpha_0") if sg.get("status") == "ok" else None
    if not isinstance(alpha0, (int, float)) or isinstance(alpha0, bool):
        alpha0 = None
    tmpl = _env().get_template("report.html")
    return tmpl.render(
        cert=certificate, sections=sections, claims=claims, counts=counts,
        definitions={k: [(lab, Markup(mm)) for lab, mm in v] for k, v in definitions.items()},
        section_math={s.key: [(lab, Markup(mm)) for lab, mm in s.math] for s in sections},
        inline_svgs={s.key: [Markup(f.inline) for f in s.figures] for s in sections},
        figure_files={s.key: [file_stem(s.key, f.name) for f in s.figures] for s in sections},
        alpha=alpha, law=law, law_source=law_source, problem=problem, target_note=target_note,
        timings=timings, quick=quick, required_rule=REQUIRED_RULE, alpha0=alpha0,
        required_sections=REQUIRED_SECTIONS, section_claims=section_claims, claim_index=claim_index,
    )
