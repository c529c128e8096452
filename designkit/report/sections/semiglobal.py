"""Report section ``"semiglobal"``: Theorem 2 made constructive — R, τ, m, G and the certified α₀,
validated by Monte Carlo.

The certificate is :func:`designkit.certificates.semiglobal.semiglobal_certificate`; the
validation is :mod:`designkit.analysis.validate`.  This section needs both the certificates and
the analysis above them, which is why it lives in the report layer (and why the former
``certificates.semiglobal.report_data`` made a cycle certificates ⇄ analysis).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from mpmath import iv

from designkit.analysis.validate import V_numpy, basin_slice, validate
from designkit.certificates.base import Verdict
from designkit.certificates.cells import CellLyapunovCertificate
from designkit.certificates.semiglobal import _lemma1_bound_iv, semiglobal_certificate
from designkit.claims import ClaimResult
from designkit.feedback.law import FeedbackLaw
from designkit.report.context import ReportContext
from designkit.sections import SectionResult
from designkit.simulation import simulate_batch
from designkit.systems import Problem

__all__ = ["section", "semiglobal_section", "validation_section"]


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"semiglobal"`` with the report's settings (ψ = 5, D_k ⊇ {x̄² + ȳ² ≤ 25 r²}).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, α, quick).

    Returns
    -------
    SectionResult
        Key ``"semiglobal"``; see :func:`semiglobal_section`.
    """
    return semiglobal_section(ctx)


def semiglobal_section(ctx: ReportContext, *, psi: float = 5.0, level: float | None = None,
                       samples: int | None = None, seed: int = 0) -> SectionResult:
    """The "semiglobal" section: α₀ with every ingredient, validation, threshold, figures.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs; ``ctx.quick``: coarser cells, 6 validation samples and no threshold
        bisection (a few seconds), the certificate re-verified on 16 + 16 cells and the α₀
        inequality in mpmath interval arithmetic (R not re-checked).
    psi : float, optional
        ψ ≥ ‖ε(0)‖ of the set B.
    level : float or None, optional
        The disc x̄² + ȳ² ≤ ``level`` inside D_k (default 25 r²).
    samples : int or None, optional
        Validation samples (see :func:`validation_section`).
    seed : int, optional
        The validation's sampling seed.

    Returns
    -------
    SectionResult
        Key ``"semiglobal"``; a failure (bad ψ included) is status ``"failed"`` with the message,
        never an exception.
    """
    problem, law, alpha, quick = ctx.problem, ctx.law, ctx.alpha, ctx.quick
    t0 = time.perf_counter()
    try:
        lev = 25.0 * problem.r**2 if level is None else float(level)
        sg = semiglobal_certificate(problem, law, psi=psi, level=lev, quick=quick)
        verdict = sg.lyapunov.verify(n_critical=16, n_random=16) if quick else None
        if quick:
            lhs = iv.mpf(sg.k1) * iv.mpf(sg.G) * iv.mpf(sg.psi) * _lemma1_bound_iv(
                sg.alpha_0, sg.tau, sg.c1) if sg.status == "ok" else None
            ok = verdict.verified and lhs is not None and lhs.b <= sg.m
            verdict = Verdict(bool(ok), verdict.margin, verdict.method + " + mpmath α₀ inequality "
                              "(quick: R not re-checked)", verdict.message)
        data: dict[str, Any] = {"certificate": sg.to_dict(verdict)}
        figures: dict[str, Any] = {}
        claims = []
        data["alpha"] = float(alpha)
        data["alpha_above_alpha_0"] = bool(sg.status == "ok" and float(alpha) > sg.alpha_0)
        if sg.status == "ok":
            vs = validation_section(problem, law, sg, quick=quick, samples=samples, seed=seed)
            data["validation"] = vs["data"]
            figures.update(vs["figures"])
            a_emp = vs["data"].get("alpha_empirical")
            if a_emp:
                data["ratio_alpha0_over_empirical"] = sg.alpha_0 / a_emp
        claims.append(ClaimResult(
            id="semiglobal_alpha0", statement="Theorem 2 / Section 3.3: " + sg.guarantee,
            method="interval cells + Lemma 1 closed form; verify() by mpmath.iv",
            status="PASS" if (sg.status == "ok" and data["certificate"]["verified"]) else "FAIL",
            evidence={"alpha_0": sg.alpha_0, "m": sg.m, "G": sg.G, "tau": sg.tau, "R": sg.R},
            margin=data["certificate"]["verification"].get("margin"), section="3.3",
            duration_s=time.perf_counter() - t0))
        return SectionResult(
            key="semiglobal", title="Theorem 2 made constructive: a certified α₀", data=data,
            figures=figures, claims=claims, status="ok" if sg.status == "ok" else "failed",
            message=sg.message,
            text=("V₀ = x̄² + ȳ² is not strict for laws with u = u_max on {x̄ ≥ 0} (L_f V₀ = 0 there), "
                  "so designkit constructs W = V₀ + μ(ρȳ − βx̄ȳ), certifies m and G on the annulus "
                  "by interval cells and solves Lemma 1 for α₀. " + sg.guarantee))
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="semiglobal", title="Theorem 2 made constructive: a certified α₀",
                             status="failed", message=f"{type(exc).__name__}: {exc}")


def _basin_figure(bs: dict[str, Any], cert: CellLyapunovCertificate) -> Any:
    """The basin slice ε(0) = (−ψ, 0, 0) at several α, coloured by outcome, with the levels of V."""
    import matplotlib  # lazy: matplotlib only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    k = len(bs["alphas"])
    fig, axes = plt.subplots(1, k, figsize=(3.2 * k, 3.2), squeeze=False)
    cmap = ListedColormap(["#2b8a3e", "#c92a2a", "#f08c00"])
    Vf = V_numpy(cert)
    X, Y = np.meshgrid(bs["x"], bs["y"])
    for ax, a, grid in zip(axes[0], bs["alphas"], bs["outcomes"], strict=True):
        ax.pcolormesh(X, Y, grid, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
        ax.contour(X, Y, Vf(X, Y), levels=list(cert.levels), colors="k", linewidths=0.8)
        ax.set_title(f"α = {a:.3g}")
        ax.set_aspect("equal")
        ax.set_xlabel("ẑ₂(0)")
    axes[0][0].set_ylabel("ẑ₃(0)")
    fig.suptitle("basin slice ε(0) = (−ψ, 0, 0): green ok, red left D_{k+1}, orange not converged",
                 fontsize=8)
    fig.tight_layout()
    return fig


def _failure_figure(problem: Problem, law: FeedbackLaw, cert: CellLyapunovCertificate, alpha: float,
                    state: dict[str, Any], t_final: float) -> Any:
    """One sampled state that leaves D_{k+1} below the empirical threshold, simulated and drawn."""
    import matplotlib  # lazy: matplotlib only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    z0 = np.array([state["z0"]])
    zh0 = np.array([state["zhat0"]])
    t_plot = min(t_final, 80.0 * problem.r)  # the exit from D_{k+1}, if any, happens early
    te = np.linspace(0, t_plot, 4000)
    res = simulate_batch(problem, law, alpha, z0, zh0, t_plot, t_eval=te, stop_on_target=False)
    zh = res.samples_zhat[0]
    zz = res.samples_z[0]
    Vf = V_numpy(cert)
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    g = cert.grid
    xs = np.linspace(g["x0"], g["x0"] + g["nx"] * g["h0"], 200)
    ys = np.linspace(g["y0"], g["y0"] + g["ny"] * g["h0"], 200)
    X, Y = np.meshgrid(xs, ys)
    ax.contour(X, Y, Vf(X, Y), levels=list(cert.levels), colors="k", linewidths=0.8)
    ax.plot(zh[:, 1], zh[:, 2], "-", lw=0.8, label="observer Π(ẑ)")
    ax.plot(zz[:, 1], zz[:, 2], "--", lw=0.8, label="state (x̃, ỹ)")
    ax.plot(*problem.feedback_target, "k*", ms=8)
    out = np.flatnonzero(Vf(zh[:, 1], zh[:, 2]) > cert.levels[1])
    if out.size:
        k = int(out[0])
        ax.plot(zh[k, 1], zh[k, 2], "rx", ms=8, label=f"leaves D_{{k+1}} at t = {te[k]:.3g}")
    ax.set_title(f"a failure below threshold: α = {alpha:.3g} (t ≤ {t_plot:.3g})", fontsize=9)
    ax.legend(fontsize=7)
    ax.set_aspect("equal")
    fig.tight_layout()
    return fig


def validation_section(problem: Problem, law: FeedbackLaw, sg: Any, *, quick: bool = False,
                       samples: int | None = None, seed: int = 0) -> dict[str, Any]:
    """The Monte Carlo validation of α₀ (:func:`designkit.analysis.validate.validate`) and its figures.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    sg : SemiGlobalCertificate
        The certificate whose α₀, ψ and Lyapunov cells are validated.
    quick : bool, optional
        6 samples on the numpy path, horizon 30 r, no threshold bisection, no figures.
    samples : int or None, optional
        Number of samples of B (default 6 quick, 1000 full).
    seed : int, optional
        The sampling seed.

    Returns
    -------
    dict
        ``{"data": the validation's JSON, "figures": {name: Figure}}``.
    """
    cert = sg.lyapunov
    n = samples if samples is not None else (6 if quick else 1000)
    # quick: the numpy path (no kernel compilation), 6 samples on [0, 30 r]; full: the compiled
    # kernel, 1000 samples on the default horizon, threshold bisection on 200 of them
    data = validate(problem, law, alpha=sg.alpha_0, psi=sg.psi, cert=cert, samples=n, seed=seed,
                    find_threshold_flag=not quick, threshold_samples=200,
                    engine="numpy" if quick else "auto", t_final=30.0 * problem.r if quick else None)
    figures: dict[str, Any] = {}
    if not quick:
        a_emp = data.get("alpha_empirical")
        fl = data.get("failures_below_threshold") or []
        if fl and data.get("alpha_failing"):
            figures["semiglobal_failure"] = _failure_figure(problem, law, cert, data["alpha_failing"],
                                                            fl[0], data["t_final"])
        base = a_emp if a_emp else sg.alpha_0
        alphas = sorted({base / 8, base / 2, base, sg.alpha_0})
        bs = basin_slice(problem, law, cert, alphas, psi=sg.psi, n_grid=31)
        figures["semiglobal_basin"] = _basin_figure(bs, cert)
        data["basin"] = {"alphas": alphas,
                         "fraction_ok": [float(np.sum(g == 0) / max(np.sum(np.isfinite(g)), 1))
                                         for g in bs["outcomes"]],
                         "points": int(np.sum(np.isfinite(bs["outcomes"][0]))),
                         "t_final": bs["t_final"]}
    return {"data": data, "figures": figures}
