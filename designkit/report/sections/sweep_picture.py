"""The (α, ψ) picture of a sweep store in the report's semiglobal section (issue 16).

``designkit report --sweep STORE`` adds to the section ``"semiglobal"`` (Theorem 2: the α₀
needed for the set B = {‖ε(0)‖ ≤ ψ, …}) one figure, ``alpha_psi_sweep``: the store's heat maps
over the grid (α of the observer (6), ψ = the initial-error radius of Section 3.3) of the
converged fraction, the bounded fraction and the median time to the target
(:func:`designkit.analysis.sweep_plot.heatmap_data`), and its numbers under
``data["sweep_picture"]``.  It is evidence beside the certificate, never a gate of the verdict:
the section's status, claims and other data are those of the section without a store.

The store is data, not trusted (:func:`check_store`): its study description must hash to the
digest it carries (and its study file, when it has one, must parse to that digest), it must
have an ``alpha`` and a ``psi`` axis, and the problem, the feedback law and the observer it was
swept with must be the report's (their JSON descriptions compared with the report's own); a
grid with ``problem``, ``u_max`` or ``law`` axes is cut at the report's values, other axes
(``radius``, ``set``, ``noise_sigma``) are pooled and named.  A store that fails a check is a
one-line ValueError before the report runs (``designkit report`` exits 2).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from designkit.analysis.sweep_plot import heatmap_data, heatmap_figure
from designkit.analysis.sweep_store import open_store
from designkit.analysis.sweep_study import study_from_dict
from designkit.feedback.law import FeedbackLaw
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.sections import SectionResult
from designkit.systems import Problem

__all__ = ["check_store", "store_fingerprint", "sweep_picture", "with_sweep_picture", "FIGURE"]

#: the figure's name in the section
FIGURE = "alpha_psi_sweep"
_POOLED = ("radius", "set", "noise_sigma")


def _canon(d: Any) -> Any:
    """A description as the store keeps it (JSON with ``default=str``), for comparison."""
    return json.loads(json.dumps(d, default=str))


def check_store(store: str | Path, problem: Problem, law: FeedbackLaw | None,
                observer: ConstantGainObserver | None) -> dict[str, Any]:
    """Re-check a sweep store against the report's closed loop (7) (module docstring).

    Parameters
    ----------
    store : str or Path
        The Zarr store written by ``designkit sweep``.
    problem : Problem
        The report's problem (5).
    law : FeedbackLaw or None
        The report's feedback law λ of (9) (None: the report has none, and no store matches).
    observer : ConstantGainObserver or None
        The report's observer (6); the store's studies use the paper's family K(α) = (αI + A')C'.

    Returns
    -------
    dict
        ``store``, ``study_name``, ``study_digest``, ``select`` (axis → value fixing the grid at
        the report's problem, u_max and law), ``pooled`` (axes pooled in the picture),
        ``fingerprint`` (:func:`store_fingerprint`).

    Raises
    ------
    ValueError
        If the store is missing or not a sweep store, its description does not hash to its
        digest, it has no α × ψ grid, or it was swept with another problem, law or observer.
    """
    ds = open_store(store)
    where = f"sweep store {store}"
    if law is None:
        raise ValueError(f"{where}: the report has no feedback law, so no sweep of a closed loop (7) "
                         "is its own")
    attrs = ds.attrs
    try:
        study = json.loads(attrs["study"])
        digest = str(attrs["study_digest"])
        probs = json.loads(attrs["problem"])
        laws = json.loads(attrs["law"])
        obs = json.loads(attrs["observer"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: its attributes are incomplete or not JSON ({exc})") from None
    if hashlib.sha256(json.dumps(study, sort_keys=True, default=list).encode()).hexdigest() != digest:
        raise ValueError(f"{where}: its study description does not hash to its digest (edited?)")
    text = attrs.get("study_file") or ""
    if text:
        try:
            parsed = study_from_dict(tomllib.loads(text), source=text)
        except (tomllib.TOMLDecodeError, ValueError) as exc:
            raise ValueError(f"{where}: its study file does not parse: {exc}") from None
        if parsed.digest != digest:
            raise ValueError(f"{where}: its study file is not the study it holds (digest differs)")
    axes = study.get("axes", {})
    if "alpha" not in axes or "psi" not in axes:
        raise ValueError(f"{where}: the picture needs an alpha × psi grid; its axes are {list(axes)}")
    base = study.get("base", {})
    want_p, want_l = _canon(problem.to_dict()), _canon(law.to_dict())
    want_o = None if observer is None else _canon(observer.to_dict())
    for pv in axes.get("problem", [base.get("problem")]):
        for uv in axes.get("u_max", [base.get("u_max")]):
            for lv in axes.get("law", [base.get("law")]):
                pkey = f"{pv}|u_max={float(uv):g}"
                if probs.get(pkey) != want_p or laws.get(f"{pkey}|{lv}") != want_l:
                    continue
                if obs.get(pkey) != want_o:
                    raise ValueError(f"{where}: it was swept with the paper's observer family "
                                     "K(α) = (αI + A')C'; the report's observer is another one")
                select = {}
                for name, val in (("problem", pv), ("u_max", uv), ("law", lv)):
                    if name in axes:
                        select[name] = repr(float(val)) if name == "u_max" else str(val)
                return {"store": str(store), "study_name": attrs.get("study_name"),
                        "study_digest": digest, "select": select,
                        "pooled": [a for a in _POOLED if a in axes],
                        "fingerprint": store_fingerprint(store)}
    swept = sorted({f"{v.get('name', '?')} on {k.split('|')[0]}" for k, v in laws.items()})
    raise ValueError(f"{where}: it was swept with {', '.join(swept)}; the report's closed loop "
                     f"({law.name} on {problem.name}, u_max = {problem.system.u_max:g}) is not among them")


def store_fingerprint(store: str | Path) -> str:
    """SHA-256 of the store's study digest and done flags (what the picture shows changes with
    them: the report's cache keys on it).

    Parameters
    ----------
    store : str or Path
        The sweep store.

    Returns
    -------
    str
    """
    ds = open_store(store)
    flags = np.asarray(ds["done"].values, dtype=float)  # xarray decodes the fill value 0 as NaN
    done = np.ascontiguousarray(flags == 1)
    return hashlib.sha256(str(ds.attrs.get("study_digest")).encode() + done.tobytes()).hexdigest()


def _json_list(a: Any) -> Any:
    arr = np.asarray(a, dtype=float)
    return [[None if not math.isfinite(v) else float(v) for v in row] for row in arr]


def sweep_picture(info: dict[str, Any], alpha: float | None = None,
                  psi: float | None = None) -> tuple[dict[str, Any], Any]:
    """The figure and the numbers of a checked store (:func:`check_store`).

    Parameters
    ----------
    info : dict
        :func:`check_store`'s result.
    alpha : float or None, optional
        The report's α, drawn as a star where (α, ψ) is a point of the grid.
    psi : float or None, optional
        The design's ψ (with ``alpha``).

    Returns
    -------
    tuple
        (data, figure): ``data`` has ``store``, ``study_name``, ``select``, ``pooled``,
        ``alpha`` and ``psi`` (the grid), ``converged_fraction``, ``bounded_fraction``,
        ``median_time`` (rows ψ, columns α; None where no trajectory was written),
        ``trajectories`` (per cell), ``bounded_rule``, ``blocks_done``, ``blocks_total``,
        ``design_point`` ([α, ψ] when drawn, else None); ``figure`` is a matplotlib Figure.
    """
    d = heatmap_data(info["store"], "alpha", "psi", select=info["select"])
    title = f"sweep store {Path(info['store']).name} (study {info['study_name']!r})"
    if info["pooled"]:
        title += "; pooled over " + ", ".join(info["pooled"])
    fig = heatmap_figure(d, title=title)
    point = None
    if alpha is not None and psi is not None:
        xs, ys = np.asarray(d["x_values"], float), np.asarray(d["y_values"], float)
        i = np.nonzero(np.isclose(xs, alpha, rtol=1e-9, atol=0.0))[0]
        j = np.nonzero(np.isclose(ys, psi, rtol=1e-9, atol=0.0))[0]
        if i.size and j.size:
            point = [float(alpha), float(psi)]
            for ax in fig.axes[:3]:  # the three maps (the colour bars come after them)
                ax.plot(i[0], j[0], marker="*", color="white", markeredgecolor="black", markersize=14)
    data = {"store": info["store"], "study_name": info["study_name"], "select": info["select"],
            "pooled": info["pooled"], "alpha": [float(v) for v in d["x_values"]],
            "psi": [float(v) for v in d["y_values"]],
            "converged_fraction": _json_list(d["converged_fraction"]),
            "bounded_fraction": _json_list(d["bounded_fraction"]),
            "median_time": _json_list(d["median_time"]),
            "trajectories": np.asarray(d["written"], dtype=int).tolist(),
            "bounded_rule": d["bounded_rule"], "blocks_done": d["blocks_done"],
            "blocks_total": d["blocks_total"], "design_point": point}
    return data, fig


def with_sweep_picture(section: Callable[[Any], SectionResult],
                       psi: float | None = None) -> Callable[[Any], SectionResult]:
    """``section`` plus, when the report's context has a ``sweep_store``, the store's picture.

    Parameters
    ----------
    section : callable
        A section function ``section(ctx) -> SectionResult`` (the report's ``semiglobal``).
    psi : float or None, optional
        The design's ψ (for the star on the maps).

    Returns
    -------
    callable
        The same section with the figure :data:`FIGURE` and ``data["sweep_picture"]`` added; the
        wrapper keeps the section's name and module (the stage's entry point is the section's).
        A store that no longer passes :func:`check_store` adds ``data["sweep_picture"] =
        {"store", "status": "failed", "message"}`` and no figure; the section's status is
        never changed (the picture does not gate the verdict).
    """

    @functools.wraps(section)
    def run(ctx: Any) -> SectionResult:
        res = section(ctx)
        store = getattr(ctx, "sweep_store", None)
        if store is None or not isinstance(res, SectionResult):
            return res
        try:  # re-checked here: the store may have changed since the report's inputs were read
            info = check_store(store, ctx.problem, ctx.law, ctx.observer)
            data, fig = sweep_picture(info, alpha=ctx.alpha, psi=psi)
        except ValueError as exc:
            res.data["sweep_picture"] = {"store": str(store), "status": "failed", "message": str(exc)}
            return res
        res.data["sweep_picture"] = data
        res.figures[FIGURE] = fig
        return res

    return run
