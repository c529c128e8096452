"""Certified vs observed over (α, ψ) for one D_k: the paper's proof, the sharper bound, simulations.

For a fixed strict W and levels (one :class:`~designkit.certificates.cells.CellLyapunovCertificate`)
both certified thresholds are functions of ψ alone:

* the paper's proof (Lemma 1 chain, :mod:`designkit.certificates.semiglobal`): m and G do not
  depend on ψ, R(ψ) = sup ‖f − (k₁ε₁, 0)‖ over D_{k+1} × {|ε₁| ≤ ψ} does (interval cells), then
  τ(ψ) = dist/(R(ψ) + 1) and α₀_paper(ψ) = :func:`~designkit.certificates.semiglobal.alpha_threshold`;
* the dissipation bound (:mod:`designkit.certificates.dissipation`): the per-cell sup |∂W/∂x̃| and
  inf −L_f W do not depend on ψ, κ_ψ and the band constants do: α₀(ψ) =
  :meth:`~designkit.certificates.dissipation.DissipationCertificate.alpha_0_for`.

The empirical boundaries come from :func:`designkit.analysis.adversarial.thresholds` at a few ψ
(samples, horizon and search stated with each point).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from designkit.analysis.adversarial import thresholds
from designkit.certificates.cells import CellLyapunovCertificate
from designkit.certificates.dissipation import DissipationCertificate, dissipation_certificate
from designkit.certificates.intervals import Interval
from designkit.certificates.lemma1 import alpha_threshold
from designkit.certificates.semiglobal import _R_cells, error_structure
from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem

__all__ = ["paper_alpha0_curve", "certified_curves", "certified_vs_observed", "frontier_figure"]


def paper_alpha0_curve(cert: CellLyapunovCertificate, psis: Any, k1: float = 2.0) -> np.ndarray:
    """α₀_paper(ψ) of the Lemma 1 chain on the certificate's W and levels, for each ψ.

    Parameters
    ----------
    cert : CellLyapunovCertificate
        W, levels, certified m, G and the cells (R is enclosed on them for each ψ).
    psis : array_like
        Values of ψ > 0.
    k1 : float
        Injection gain (2 for the drone).

    Returns
    -------
    numpy.ndarray
        α₀_paper per ψ (∞ where m ≤ 0).

    Raises
    ------
    ValueError
        If a ψ is not positive.
    """
    ps = np.atleast_1d(np.asarray(psis, float))
    if np.any(~(ps > 0)) or np.any(~np.isfinite(ps)):
        raise ValueError(f"psis must be positive numbers; got {psis!r}")
    c1 = float(error_structure(cert.problem)["c1"])
    c_in, c_out = cert.levels
    dist = float(((Interval.point(c_out) - Interval.point(c_in)) / Interval.point(cert.grad_sup)).lo)
    out = np.empty(len(ps))
    for i, psi in enumerate(ps):
        Rb, _ = _R_cells(cert, float(psi), (k1, 0.0))
        R = float(np.max(Rb))
        tau = float((Interval.point(dist) / (Interval.point(R) + 1.0)).lo)
        out[i] = alpha_threshold(m=cert.m, G=cert.G, psi=float(psi), tau=tau, k1=k1, c1=c1)
    return out


def certified_curves(dc: DissipationCertificate, psis: Any,
                     paper: CellLyapunovCertificate | None = None) -> dict[str, list[float | None]]:
    """Both certified α₀(ψ): the dissipation bound on dc's W, the paper's on ``paper``'s W.

    Parameters
    ----------
    dc : DissipationCertificate
        The sharper bound.
    psis : array_like
        Values of ψ > 0.
    paper : CellLyapunovCertificate or None
        The W of the paper's proof (its own choice, for its own bound); default dc's W.

    Returns
    -------
    dict
        ``psi``, ``alpha_0`` (dissipation) and ``alpha_0_paper`` (Lemma 1 chain) lists.
    """
    ps = np.atleast_1d(np.asarray(psis, float))
    sharp = [dc.alpha_0_for(float(p)) for p in ps]
    pap = paper_alpha0_curve(dc.lyapunov if paper is None else paper, ps, dc.k1)
    return {"psi": ps.tolist(), "alpha_0": [float(a) for a in sharp],
            "alpha_0_paper": [float(a) if math.isfinite(a) else None for a in pap]}


def certified_vs_observed(problem: Problem, law: FeedbackLaw, dc: DissipationCertificate, *,
                          paper: CellLyapunovCertificate | None = None,
                          psis_empirical: Any = (0.5, 1.0, 2.0, 5.0, 10.0),
                          psis_certified: Any | None = None, search: dict[str, Any] | None = None,
                          alpha_min: float = 1e-3, alpha_min_converged: float = 1e-2,
                          engine: str = "auto",
                          progress: Callable[[str, float], None] | None = None) -> dict[str, Any]:
    """The data of the picture: certified curves on a ψ grid, empirical thresholds at a few ψ.

    Parameters
    ----------
    problem, law : Problem, FeedbackLaw
        The closed loop (7).
    dc : DissipationCertificate
        For the default B: its W, levels and cells are reused for every ψ.
    paper : CellLyapunovCertificate or None
        The paper's proof's W (default dc's W).
    psis_empirical : sequence of float
        ψ at which both empirical thresholds are searched adversarially.
    psis_certified : sequence of float or None
        ψ grid of the certified curves (default 41 values log-spaced over the empirical range).
    search : dict or None
        :func:`designkit.analysis.adversarial.search_worst` settings.
    alpha_min, alpha_min_converged : float
        Smallest α of the boundedness / convergence descents.
    engine : str
        Simulator engine.
    progress : callable or None
        ``progress(message, fraction)``.

    Returns
    -------
    dict
        ``certified`` (:func:`certified_curves`), ``empirical`` (one record per ψ: ``psi``,
        ``alpha_0``, ``alpha_0_paper``, ``alpha_bounded``, ``alpha_converged``, ratios, the
        search records' settings) and ``duration_s``.
    """
    t0 = time.perf_counter()
    pe = [float(p) for p in psis_empirical]
    if psis_certified is None:
        lo, hi = min(pe + [dc.psi]) / 2, max(pe + [dc.psi]) * 2
        psis_certified = np.geomspace(lo, hi, 41)
    cur = certified_curves(dc, psis_certified, paper)
    emp = []
    for i, psi in enumerate(pe):
        d = dc if psi == dc.psi else dissipation_certificate(problem, law, psi=psi, lyapunov=dc.lyapunov,
                                                             level=dc.level)
        a0p = float(paper_alpha0_curve(dc.lyapunov if paper is None else paper, [psi], dc.k1)[0])
        th = thresholds(problem, law, d, alpha_hi=max(d.alpha_0, 1.0), alpha_min=alpha_min,
                        alpha_min_converged=alpha_min_converged, search=search, engine=engine)
        ab, ac = th["alpha_bounded"], th["alpha_converged"]
        emp.append({
            "psi": psi, "alpha_0": d.alpha_0, "alpha_0_paper": a0p if math.isfinite(a0p) else None,
            "alpha_bounded": ab, "alpha_converged": ac,
            "alpha_bounded_failing": th["bounded"].get("alpha_failing"),
            "alpha_converged_failing": th["converged"].get("alpha_failing"),
            "ratio_alpha0_over_bounded": (d.alpha_0 / ab) if ab else None,
            "ratio_paper_over_bounded": (a0p / ab) if ab else None,
            "bounded_message": th["bounded"]["message"],
            "converged_message": th["converged"]["message"],
            "search": th["bounded"]["search"], "tried_bounded": th["bounded"]["tried"],
            "tried_converged": th["converged"]["tried"],
        })
        if progress:
            progress(f"ψ = {psi:g}: α_bounded = {ab}, α_converged = {ac}", (i + 1) / len(pe))
    return {"certified": cur, "empirical": emp, "levels": list(dc.levels), "level": dc.level,
            "duration_s": time.perf_counter() - t0}


def frontier_figure(data: dict[str, Any], design: tuple[float, float] | None = None) -> Any:
    """Log–log picture over (ψ, α): certified regions above both curves, empirical thresholds.

    Parameters
    ----------
    data : dict
        :func:`certified_vs_observed` output (``empirical`` may be empty: certified curves only).
    design : tuple of float or None
        (ψ, α) of the shipped design, drawn as a star.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib  # lazy: matplotlib only when a figure is drawn

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.subplots()
    cur = data["certified"]
    ps = np.array(cur["psi"], float)
    a0 = np.array(cur["alpha_0"], float)
    ap = np.array([np.nan if v is None else v for v in cur["alpha_0_paper"]], float)
    top = max(np.nanmax(ap) if np.any(np.isfinite(ap)) else 1.0, np.nanmax(a0)) * 3
    floor = 1e-3
    ax.fill_between(ps, np.maximum(a0, floor), top, color="#2b8a3e", alpha=0.18,
                    label="certified (dissipation bound)")
    ax.fill_between(ps, np.maximum(np.nan_to_num(ap, nan=top), floor), top, color="#1c7ed6",
                    alpha=0.18, label="certified (paper's proof, Lemma 1)")
    ax.plot(ps, np.maximum(a0, floor), "-", color="#2b8a3e", lw=1.6)
    ax.plot(ps, ap, "-", color="#1c7ed6", lw=1.6)
    emp = data.get("empirical") or []
    for key, mk, col, lab in (("alpha_bounded", "v", "#c92a2a", "empirical: bounded (adversarial)"),
                              ("alpha_converged", "o", "#f08c00", "empirical: converged (adversarial)")):
        xs, ys, zs = [], [], []
        for e in emp:
            v = e.get(key)
            if v is None:
                continue
            (xs if v > 0 else zs).append(e["psi"])
            if v > 0:
                ys.append(v)
        if xs:
            ax.plot(xs, ys, mk + "--", color=col, ms=6, lw=1.0, label=lab)
        if zs:
            tk = "tried_bounded" if key == "alpha_bounded" else "tried_converged"
            smallest = min(e[tk][-1][0] for e in emp if e.get(key) == 0)
            ax.plot(zs, [floor * 1.15] * len(zs), mk, color=col, ms=6, mfc="none",
                    label=lab.replace("empirical: ", "") + f": held at every α tried (≥ {smallest:.2g})")
    if design is not None:
        ax.plot([design[0]], [design[1]], "*", color="k", ms=12,
                label=f"design ψ = {design[0]:g}, α = {design[1]:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylim(floor, top)
    ax.set_xlim(ps.min(), ps.max())
    ax.set_xlabel("ψ (‖ε(0)‖ ≤ ψ)")
    ax.set_ylabel("α")
    lv = data.get("level")
    ax.set_title(f"certified vs observed, D_k ⊇ {{x̄² + ȳ² ≤ {lv:g}}}" if lv else "certified vs observed",
                 fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(True, which="both", alpha=0.25)
    return fig
