"""Heat maps from a sweep store: converged / bounded fraction and median time over two named axes.

For each cell (x_i, y_j) of the two chosen grid axes the statistics pool every written trajectory
of the other axes (or of the values chosen with ``select``) and of the ``sample`` dimension:

* converged fraction = #{status = converged} / #{written};
* bounded fraction   = #{status ∈ {converged, horizon} and max W ≤ c} / #{written} — the check
  of Section 3.3 that Π(ẑ) stays in D_{k+1} = {W ≤ c} — when the study recorded W with a
  level c, else #{status ∈ {converged, horizon}} / #{written} (never left the box);
* median time = the median of ``time_to_target`` over the converged trajectories (NaN if none).

Blocks not yet written count nowhere (their cells are NaN, drawn blank), so a partial store
gives an honest partial picture.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from designkit.analysis.sweep_store import open_store

__all__ = ["heatmap_data", "heatmap_figure", "plot_heatmaps"]


def _coord_value(ds: Any, dim: str, raw: str) -> Any:
    vals = ds[dim].values
    if vals.dtype.kind in "fi":
        try:
            v = float(raw)
        except ValueError:
            raise ValueError(f"select {dim}={raw!r}: {dim} takes numbers ({vals.tolist()})") from None
        k = np.nonzero(np.isclose(vals, v, rtol=1e-12, atol=0.0))[0]
    else:
        k = np.nonzero(vals.astype(str) == raw)[0]
    if k.size == 0:
        raise ValueError(f"select {dim}={raw!r}: not a value of the axis; values: {vals.tolist()}")
    return vals[k[0]]


def heatmap_data(store: str | Path, x: str = "alpha", y: str = "psi",
                 select: dict[str, str] | None = None) -> dict[str, Any]:
    """The three statistics of the module docstring on the (x, y) grid of a sweep store.

    Parameters
    ----------
    store : str or Path
        The Zarr store written by :func:`~designkit.analysis.sweep.sweep`.
    x, y : str
        Names of two grid axes of the study (columns and rows of the maps).
    select : dict, optional
        Axis name → value (as text) fixing other axes; axes neither plotted nor selected are
        pooled.

    Returns
    -------
    dict
        ``x``, ``y`` (names), ``x_values``, ``y_values``, ``converged_fraction``,
        ``bounded_fraction``, ``median_time`` (arrays of shape (len y, len x)), ``written``
        (trajectories per cell), ``bounded_rule``, ``blocks_done``, ``blocks_total``.

    Raises
    ------
    ValueError
        If an axis is not a grid axis of the store, x = y, or a selected value does not exist.
    """
    ds = open_store(store)
    study = json.loads(ds.attrs["study"])
    axes = list(study["axes"])
    for nm, v in (("x", x), ("y", y)):
        if v not in axes:
            raise ValueError(f"{nm} axis {v!r} is not an axis of the study; axes: {axes}")
    if x == y:
        raise ValueError(f"x and y must be two different axes; got {x!r} twice")
    sel = {}
    for k, v in (select or {}).items():
        if k not in axes or k in (x, y):
            raise ValueError(f"select {k}: not a grid axis other than x and y; axes: {axes}")
        sel[k] = _coord_value(ds, k, str(v))
    if sel:
        ds = ds.sel(sel)
    codes = json.loads(ds.attrs["status_codes"])
    status = np.asarray(ds["status"].transpose(y, x, ...).values, dtype=float)  # NaN = not written
    written = np.isfinite(status)
    conv = status == codes["converged"]
    bounded = conv | (status == codes["horizon"])
    W = study.get("W")
    rule = "status in {converged, horizon}"
    if W is not None and W.get("level") is not None and "max_W" in ds:
        mw = np.asarray(ds["max_W"].transpose(y, x, ...).values, dtype=float)
        bounded &= mw <= W["level"]
        rule += f" and max W <= {W['level']:g}"
    ttt = np.asarray(ds["time_to_target"].transpose(y, x, ...).values, dtype=float) \
        if "time_to_target" in ds else np.full(status.shape, np.nan)
    ax = tuple(range(2, status.ndim))
    n = written.sum(axis=ax)
    with np.errstate(invalid="ignore", divide="ignore"):
        cf = np.where(n > 0, conv.sum(axis=ax) / n, np.nan)
        bf = np.where(n > 0, bounded.sum(axis=ax) / n, np.nan)
    flat_t = np.where(conv, ttt, np.nan).reshape(status.shape[0], status.shape[1], -1)
    med = np.full(cf.shape, np.nan)
    for i in range(med.shape[0]):
        for j in range(med.shape[1]):
            row = flat_t[i, j]
            row = row[np.isfinite(row)]
            if row.size:
                med[i, j] = float(np.median(row))
    done = np.asarray(open_store(store)["done"].values) == 1
    return {"x": x, "y": y, "x_values": ds[x].values.tolist(), "y_values": ds[y].values.tolist(),
            "converged_fraction": cf, "bounded_fraction": bf, "median_time": med, "written": n,
            "bounded_rule": rule, "select": {k: str(v) for k, v in sel.items()},
            "blocks_done": int(done.sum()), "blocks_total": int(done.size)}


def plot_heatmaps(store: str | Path, out: str | Path, x: str = "alpha", y: str = "psi",
                  select: dict[str, str] | None = None) -> dict[str, Any]:
    """Draw the converged fraction, bounded fraction and median time maps into ``out``.

    Parameters
    ----------
    store : str or Path
        The sweep store.
    out : str or Path
        The figure file (``.png``, ``.svg`` or ``.pdf``).
    x, y : str
        Grid axes of the columns and rows.
    select : dict, optional
        Fixed values of other axes (:func:`heatmap_data`).

    Returns
    -------
    dict
        :func:`heatmap_data` with the arrays as lists, and ``figure`` (the file written).

    Raises
    ------
    ValueError
        If ``out`` has another suffix, or :func:`heatmap_data` raises.
    """
    out = Path(out)
    if out.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ValueError(f"the figure file must end in .png, .svg or .pdf; got {str(out)!r}")
    d = heatmap_data(store, x, y, select)
    fig = heatmap_figure(d)
    fig.savefig(out, dpi=110)
    res = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}
    res["figure"] = str(out)
    return res


def heatmap_figure(d: dict[str, Any], title: str | None = None) -> Any:
    """The three maps of :func:`heatmap_data`'s output as one matplotlib figure (no pyplot).

    Parameters
    ----------
    d : dict
        The output of :func:`heatmap_data`.
    title : str, optional
        A first line of the figure's title (the second says blocks written and the bounded rule).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure  # no pyplot: no global backend state

    x, y = d["x"], d["y"]
    fig = Figure(figsize=(13, 3.8), layout="constrained")
    axs = fig.subplots(1, 3)
    panels = [("converged fraction", d["converged_fraction"], "viridis", (0, 1)),
              ("bounded fraction", d["bounded_fraction"], "viridis", (0, 1)),
              ("median time to target", d["median_time"], "magma", (None, None))]
    xl = [f"{v:g}" if isinstance(v, float) else str(v) for v in d["x_values"]]
    yl = [f"{v:g}" if isinstance(v, float) else str(v) for v in d["y_values"]]
    for axis, (name, data, cmap, (lo, hi)) in zip(axs, panels, strict=True):
        im = axis.imshow(np.ma.masked_invalid(np.asarray(data, dtype=float)), origin="lower",
                         aspect="auto", cmap=cmap, vmin=lo, vmax=hi)
        axis.set_xticks(range(len(xl)), xl, rotation=45 if len(xl) > 8 else 0)
        axis.set_yticks(range(len(yl)), yl)
        axis.set_xlabel("α" if x == "alpha" else ("ψ" if x == "psi" else x))
        axis.set_ylabel("α" if y == "alpha" else ("ψ" if y == "psi" else y))
        axis.set_title(name)
        fig.colorbar(im, ax=axis)
    sub = f"{d['blocks_done']}/{d['blocks_total']} blocks; bounded: {d['bounded_rule']}"
    if d["select"]:
        sub += "; " + ", ".join(f"{k}={v}" for k, v in d["select"].items())
    fig.suptitle(sub if title is None else f"{title}\n{sub}", fontsize=9)
    return fig
