"""Matplotlib figures as deterministic SVG (inline in the page and as files) and PNG.

SVG output is made reproducible by a fixed ``svg.hashsalt`` (matplotlib otherwise draws random
ids) and ``metadata={'Date': None}``.  For inlining several figures into one HTML page the ids
matplotlib gives to clip paths, markers and glyphs are prefixed per figure, so two figures never
share an ``id`` (duplicate ids are invalid HTML and make ``url(#…)`` references ambiguous).
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from typing import Any

__all__ = ["RenderedFigure", "render_figure", "SVG_HASHSALT"]

SVG_HASHSALT = "designkit-report"
PNG_DPI = 110

_ID_RE = re.compile(r'\bid="([^"]+)"')


@dataclass(frozen=True)
class RenderedFigure:
    """One figure rendered: ``svg`` (standalone file text), ``inline`` (for the page), ``png`` bytes.

    Parameters
    ----------
    name : str
        The figure's name in its section.
    svg : str
        The standalone SVG file.
    inline : str
        The SVG for the page (ids made unique per section).
    png : bytes
        The PNG file.
    width_pt, height_pt : float
        The figure's size in points.
    """

    name: str
    svg: str
    inline: str
    png: bytes
    width_pt: float
    height_pt: float


def _safe_name(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-")
    return s or "figure"


def _prefix_ids(svg: str, prefix: str) -> str:
    """Prefix every ``id`` of an SVG document and every reference to it (``#id``)."""
    ids = set(_ID_RE.findall(svg))
    if not ids:
        return svg
    # one pass over all references: id="x", href="#x", xlink:href="#x", url(#x)
    pattern = re.compile(
        r'(\bid=")([^"]+)(")|(href="#)([^"]+)(")|(url\(#)([^)]+)(\))'
    )

    def repl(m: re.Match[str]) -> str:
        for i in (1, 4, 7):
            if m.group(i) is not None:
                ident = m.group(i + 1)
                if ident in ids:
                    return f"{m.group(i)}{prefix}{ident}{m.group(i + 2)}"
                return m.group(0)
        return m.group(0)  # pragma: no cover

    return pattern.sub(repl, svg)


def render_figure(name: str, fig: Any, *, key: str = "") -> RenderedFigure:
    """Render a matplotlib ``Figure`` to SVG (deterministic) and PNG, and close it.

    ``key`` (the section key) makes the inline ids unique across the page.

    Parameters
    ----------
    name : str
        The figure's name in its section.
    fig : matplotlib.figure.Figure
        The figure (closed afterwards).
    key : str, optional
        The section key.

    Returns
    -------
    RenderedFigure
        SVG file text, inline SVG and PNG bytes.
    """
    import matplotlib
    import matplotlib.pyplot as plt

    if not hasattr(fig, "savefig"):
        raise TypeError(f"figure {name!r} is not a matplotlib Figure: {type(fig).__name__}")
    with matplotlib.rc_context({"svg.hashsalt": SVG_HASHSALT, "svg.fonttype": "path"}):
        buf = io.StringIO()
        fig.savefig(buf, format="svg", metadata={"Date": None})
        svg = buf.getvalue()
        pbuf = io.BytesIO()
        fig.savefig(pbuf, format="png", dpi=PNG_DPI, metadata={"Software": None})
    w_in, h_in = fig.get_size_inches()
    plt.close(fig)
    body = svg[svg.index("<svg"):]
    prefix = f"{_safe_name(key)}-{_safe_name(name)}-"
    inline = _prefix_ids(body, prefix)
    inline = re.sub(r"<!--.*?-->|<metadata>.*?</metadata>", "", inline, flags=re.S)
    inline = inline.replace("<svg ", f'<svg class="figure" role="img" aria-label="{_esc(name)}" ', 1)
    return RenderedFigure(name=name, svg=svg, inline=inline, png=pbuf.getvalue(),
                          width_pt=float(w_in) * 72.0, height_pt=float(h_in) * 72.0)


def _esc(s: str) -> str:
    return s.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")


def file_stem(key: str, name: str) -> str:
    """File name (without extension) of a figure under ``DIR/figures/``.

    Parameters
    ----------
    key : str
        The section key.
    name : str
        The figure's name.

    Returns
    -------
    str
        ``<key>__<name>`` with unsafe characters replaced.
    """
    return f"{_safe_name(key)}__{_safe_name(name)}"
