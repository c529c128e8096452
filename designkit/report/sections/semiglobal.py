"""Report section ``"semiglobal"``: Theorem 2 made constructive — the design's verdict, two
certified α₀ (the paper's Lemma 1 chain and the dissipation bound), the empirical thresholds and
the picture of certified vs observed.

The certificates are :func:`designkit.certificates.semiglobal.semiglobal_certificate` (the
paper's proof) and :func:`designkit.certificates.dissipation.dissipation_certificate` (the
sharper bound); the verdict on the design is :func:`designkit.certificates.design.design_verdict`;
the validation and the thresholds are :mod:`designkit.analysis.validate` and
:mod:`designkit.analysis.adversarial`.  This section needs both the certificates and the analysis
above them, which is why it lives in the report layer.

**The default design** (what ``designkit report`` ships): the recommended law, the paper's
observer at the report's α (default 3, the decay-rate maximizer of the observer section: the
error decays at rate 1 at the target), and B = {Π(ẑ(0)) ∈ D_k ⊇ disc x̄² + ȳ² ≤ 25 r²,
‖ε(0)‖ ≤ ψ = 2}.  α is kept at the decay-rate optimum and the set is chosen inside what the
dissipation bound certifies there (α₀(ψ = 2) ≈ 1.0 < 3, the largest ψ certified at α = 3 is ≈ 3.4),
so the design is certified with a factor ≈ 3 of margin in α; the page reports the largest
certified ψ at the report's α and the smallest certified α for this B.

**Another problem** (the observer designed by LMI): with a gain family K(α) = K₀ + αK₁ from the
design to which Theorem 2 applies (:func:`designkit.certificates.general.theorem2_applicability`),
α₀ is computed with Lemma 1 in ‖·‖_P (:func:`semiglobal_certificate` with the family and its P)
for the same set B as the drone's (ψ = 2 in ‖·‖_P, D_k ⊇ the disc of level 25 r²) when the law's
certificate for (9) is global; the section's ``data["theorem2"]`` carries α₀ and whether the
report's α exceeds it (the design verdict, ``design.theorem2``).  A fixed gain, a family that
fails (i)/(ii), or a law certified only on a region: "not applicable" with the reason.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from mpmath import iv

from designkit.analysis.adversarial import bounded_check, thresholds
from designkit.analysis.frontier import certified_vs_observed, frontier_figure
from designkit.analysis.validate import V_numpy, basin_slice, sample_B, validate
from designkit.certificates.base import Verdict
from designkit.certificates.cells import CellLyapunovCertificate
from designkit.certificates.design import design_verdict
from designkit.certificates.dissipation import ARGUMENT, DissipationCertificate, dissipation_certificate
from designkit.certificates.general import theorem2_applicability
from designkit.certificates.semiglobal import _lemma1_bound_iv, semiglobal_certificate
from designkit.claims import ClaimResult
from designkit.feedback.law import FeedbackLaw
from designkit.report.context import ReportContext
from designkit.sections import SectionResult
from designkit.simulation import simulate_batch
from designkit.systems import Problem

__all__ = ["section", "semiglobal_section", "validation_section", "DEFAULT_PSI", "DEFAULT_LEVEL_R2",
           "DESIGN_CHOICE"]

#: The default set B: ψ and the disc level in units of r² (module docstring).
DEFAULT_PSI = 2.0
DEFAULT_LEVEL_R2 = 25.0
#: Adversarial search settings of the report (lighter than the benchmark's defaults).
REPORT_SEARCH = {"samples": 128, "starts": 4, "generations": 5, "population": 6}
DESIGN_CHOICE = (
    "α is the observer section's decay-rate maximizer (the error decays at rate 1 at the target); "
    "B is the disc x̄² + ȳ² ≤ 25 r² inside D_k with ψ = 2, inside what the dissipation bound "
    "certifies at that α (the largest certified ψ there is reported below), so the shipped design "
    "is certified with margin; the paper's proof alone would need α ≥ α₀_paper for this B.")


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"semiglobal"`` with the report's settings (ψ = 2, D_k ⊇ {x̄² + ȳ² ≤ 25 r²}).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, α, quick).

    Returns
    -------
    SectionResult
        Key ``"semiglobal"``; see :func:`semiglobal_section`.  For a designed observer (a
        problem other than the drone) ``"not applicable"`` with the reason of
        :func:`designkit.certificates.general.theorem2_applicability`.
    """
    if ctx.is_designed:
        if ctx.family is not None:
            return family_semiglobal_section(ctx)
        d = ctx.observer_design
        app = theorem2_applicability(ctx.problem, ctx.observer, None if d is None else d.P,
                                     family_reason=None if d is None else d.family_reason)
        return SectionResult(
            key="semiglobal", title="Theorem 2: the semi-global α₀", data={"theorem2": app},
            status="not applicable", message=app["reason"],
            text=("This problem's observer gives a local guarantee for the coupled loop; the region "
                  "certified is the feedback law's (the Lyapunov section)."))
    return semiglobal_section(ctx)


def _law_is_global(law: FeedbackLaw) -> bool:
    """Whether the law's stored certificate for (9) is global (re-proved by the Lyapunov section)."""
    cert = law.certificate if isinstance(law.certificate, dict) else {}
    reg = cert.get("certified_region") if isinstance(cert.get("certified_region"), dict) else {}
    return bool(cert.get("region") == "global" or reg.get("kind") == "global")


def family_semiglobal_section(ctx: ReportContext, *, psi: float = DEFAULT_PSI,
                              level: float | None = None) -> SectionResult:
    """Theorem 2's α₀ with Lemma 1 in ‖·‖_P for the designed gain family at the report's α.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs with a designed family (``ctx.family``, ``ctx.observer_design.family``
        for P and γ₀) and α.
    psi : float, optional
        ψ ≥ ‖ẑ(0) − z(0)‖_P of the set B.
    level : float or None, optional
        The disc x̄² + ȳ² ≤ ``level`` inside D_k (default 25 r²).

    Returns
    -------
    SectionResult
        Key ``"semiglobal"``: ``"ok"`` with the claim ``semiglobal_alpha0_pnorm`` when the chain is
        computed and verifies (whatever α: the design verdict compares α with α₀), ``"not
        applicable"`` when Theorem 2 does not apply or the law is certified only on a region,
        ``"failed"`` with the reason otherwise.  ``data["theorem2"]`` holds ``applies``,
        ``reason``, ``alpha_0``, ``alpha``, ``alpha_above_alpha_0``, ``verified``, ``guarantee``;
        ``data["pnorm_chain"]`` the chain (:meth:`SemiGlobalCertificate.to_dict`).
    """
    title = "Theorem 2: the semi-global α₀ (Lemma 1 in ‖·‖_P)"
    problem, law, alpha, fam = ctx.problem, ctx.law, float(ctx.alpha), ctx.observer_design.family
    app = theorem2_applicability(problem, ctx.family, fam["P"], gamma0=float(fam["gamma0"]))
    app["alpha"] = alpha
    if not app["applies"]:
        return SectionResult(key="semiglobal", title=title, data={"theorem2": app},
                             status="not applicable", message=app["reason"])
    if not _law_is_global(law):
        app.update(applies=False, reason=(
            "not applicable: the semi-global chain needs the law's global asymptotic stability for "
            "(9) (Section 3.2); this law is certified only on a region, so the coupled loop's "
            "guarantee stays local"))
        return SectionResult(key="semiglobal", title=title, data={"theorem2": app},
                             status="not applicable", message=app["reason"])
    t0 = time.perf_counter()
    try:
        lev = DEFAULT_LEVEL_R2 * problem.r**2 if level is None else float(level)
        sg = semiglobal_certificate(problem, law, psi=psi, level=lev, quick=ctx.quick,
                                    observer=ctx.family, P=fam["P"], gamma0=float(fam["gamma0"]))
        v = sg.verify()
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        app.update(verified=False, alpha_0=None, alpha_above_alpha_0=False,
                   message=f"{type(exc).__name__}: {exc}")
        return SectionResult(key="semiglobal", title=title, data={"theorem2": app}, status="failed",
                             message=f"the P-norm chain could not be computed: {type(exc).__name__}: {exc}")
    ok = sg.status == "ok" and v.verified
    above = bool(ok and alpha > sg.alpha_0)
    app.update(alpha_0=sg.alpha_0, alpha_above_alpha_0=above, verified=bool(ok), psi=psi, level=lev,
               levels=list(sg.levels), guarantee=sg.guarantee, mu=sg.mu, c=sg.c1, k_eff=sg.k1)
    if ok and not above:
        app["message"] = (f"α = {alpha:g} ≤ α₀ = {sg.alpha_0:.6g}: the semi-global guarantee does not "
                          f"cover this α; rerun with --alpha > α₀ (e.g. --alpha {1.05 * sg.alpha_0:.4g})")
    claim = ClaimResult(
        id="semiglobal_alpha0_pnorm",
        statement="Theorem 2 / Section 3.3 with Lemma 1 in ‖·‖_P (the designed family): " + sg.guarantee,
        method="P-norm constants (exact where rational) + interval cells + Lemma 1 closed form at αμ; "
               "verify() recomputes μ, c, the injection, R (mpmath.iv sample), τ and the α₀ inequality",
        status="PASS" if ok else "FAIL",
        evidence={"alpha_0": sg.alpha_0, "mu": sg.mu, "c": sg.c1, "k_eff": sg.k1, "m": sg.m, "G": sg.G,
                  "tau": sg.tau, "R": sg.R, "alpha": alpha},
        margin=v.margin, section="3.3", duration_s=time.perf_counter() - t0)
    text = (f"The designed family K(α) = K₀ + αK₁ has (K₁)_F = 0 and a non-increasing ‖ε‖_P "
            f"(PK₁ = νC', ν = {sg.pnorm['nu']:.6g}); with e = Cε and w = |e|_(W⁻¹) ≤ ‖ε‖_P, "
            f"ẇ ≤ −αμw + cψ with μ = {sg.mu:.6g} and c = {sg.c1:.6g} (Lemma 1 in ‖·‖_P), and the "
            f"injection (K₀)_F Cε enters ẑ_F with k_eff = {sg.k1:.6g} per unit of w.  The chain "
            f"R = {sg.R:.6g}, τ = {sg.tau:.6g}, m = {sg.m:.6g}, G = {sg.G:.6g} gives α₀ = "
            f"{sg.alpha_0:.6g}; the report's α = {alpha:g} is "
            + ("above it: " + sg.guarantee + "." if above else
               "not above it: the guarantee needs --alpha > α₀."))
    return SectionResult(key="semiglobal", title=title,
                         # "pnorm_chain", not "certificate": that key is the paper's chain, which
                         # `designkit check` re-proves with k₁ = 2 (analysis.recheck)
                         data={"theorem2": app, "pnorm_chain": sg.to_dict(v), "alpha": alpha,
                               "alpha_0": sg.alpha_0, "alpha_above_alpha_0": above},
                         claims=[claim], status="ok" if ok else "failed",
                         message=app.get("message", "") if ok else (sg.message or v.message), text=text)


def _paper_quick_verdict(sg: Any) -> Verdict:
    verdict = sg.lyapunov.verify(n_critical=16, n_random=16)
    lhs = iv.mpf(sg.k1) * iv.mpf(sg.G) * iv.mpf(sg.psi) * _lemma1_bound_iv(
        sg.alpha_0, sg.tau, sg.c1, rate_factor=sg.mu) if sg.status == "ok" else None
    ok = verdict.verified and lhs is not None and lhs.b <= sg.m
    return Verdict(bool(ok), verdict.margin, verdict.method + " + mpmath α₀ inequality "
                   "(quick: R not re-checked)", verdict.message)


def semiglobal_section(ctx: ReportContext, *, psi: float = DEFAULT_PSI, level: float | None = None,
                       samples: int | None = None, seed: int = 0) -> SectionResult:
    """The "semiglobal" section: the design verdict, both α₀, validation, thresholds, figures.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs; ``ctx.quick``: coarser cells, 6 validation samples, no adversarial
        search (the picture shows the certified curves only), the paper's chain re-verified on
        16 + 16 cells and its α₀ inequality in mpmath interval arithmetic (R not re-checked).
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
        Key ``"semiglobal"``; ``data["design"]`` is the verdict on the design (law, observer, α,
        B, ψ) that ``certificate.json`` carries as ``design``.  A failure (bad ψ included) is
        status ``"failed"`` with the message, never an exception.
    """
    problem, law, alpha, quick = ctx.problem, ctx.law, ctx.alpha, ctx.quick
    t0 = time.perf_counter()
    try:
        lev = DEFAULT_LEVEL_R2 * problem.r**2 if level is None else float(level)
        sg = semiglobal_certificate(problem, law, psi=psi, level=lev, quick=quick)
        verdict = _paper_quick_verdict(sg) if quick else sg.verify()
        dc = dissipation_certificate(problem, law, psi=psi, level=lev, quick=quick)
        vd = dc.verify()
        data: dict[str, Any] = {"certificate": sg.to_dict(verdict)}
        data["certificate"]["alpha_0_paper"] = sg.alpha_0
        data["dissipation"] = dc.to_dict(vd)
        data["argument"] = [{"step": a, "inequality": b, "rests_on": c, "tolerance": d}
                            for a, b, c, d in ARGUMENT]
        design = design_verdict(dc, alpha, verdict=vd, alpha_0_paper=sg.alpha_0,
                                choice=DESIGN_CHOICE)
        data["design"] = design.to_dict()
        figures: dict[str, Any] = {}
        claims = []
        data["alpha"] = float(alpha)
        data["alpha_0"] = dc.alpha_0
        data["alpha_0_paper"] = sg.alpha_0
        data["alpha_above_alpha_0"] = bool(dc.status == "ok" and float(alpha) >= dc.alpha_0)
        data["alpha_above_alpha_0_paper"] = bool(sg.status == "ok" and float(alpha) > sg.alpha_0)
        if dc.status == "ok":
            vs = validation_section(problem, law, dc, alpha=float(alpha), quick=quick,
                                    samples=samples, seed=seed, paper=sg.lyapunov)
            data["validation"] = vs["data"]
            figures.update(vs["figures"])
            emp = vs["data"].get("empirical") or {}
            for k in ("alpha_bounded", "alpha_converged", "ratio_alpha0_over_bounded",
                      "ratio_alpha0_paper_over_bounded"):
                if k in emp:
                    data["design"][k] = emp[k]
            fr = vs.get("frontier")
            if fr is not None:
                data["frontier"] = fr
                figures["certified_vs_observed"] = frontier_figure(fr, design=(dc.psi, float(alpha)))
        claims.append(ClaimResult(
            id="semiglobal_alpha0", statement="Theorem 2 / Section 3.3 (the paper's proof): "
            + sg.guarantee,
            method="interval cells + Lemma 1 closed form; verify() by mpmath.iv",
            status="PASS" if (sg.status == "ok" and data["certificate"]["verified"]) else "FAIL",
            evidence={"alpha_0": sg.alpha_0, "m": sg.m, "G": sg.G, "tau": sg.tau, "R": sg.R},
            margin=data["certificate"]["verification"].get("margin"), section="3.3",
            duration_s=time.perf_counter() - t0))
        claims.append(ClaimResult(
            id="semiglobal_alpha0_dissipation", statement="Theorem 2 / Section 3.3 (dissipation "
            "bound): " + dc.guarantee,
            method=("identity (10) ∫ε₁² ≤ ψ²/(2α) + band crossing, κ_ψ on interval cells; "
                    "verify() by exact cover + mpmath.iv"),
            status="PASS" if (dc.status == "ok" and vd.verified) else "FAIL",
            evidence={"alpha_0": dc.alpha_0, "phi": dc.phi, "kappa_max": float(np.max(dc.kappas)),
                      "levels": list(dc.levels)},
            margin=vd.margin, section="3.3", duration_s=time.perf_counter() - t0))
        ok = sg.status == "ok" and dc.status == "ok"
        return SectionResult(
            key="semiglobal", title="Theorem 2 made constructive: the design, a certified α₀",
            data=data, figures=figures, claims=claims, status="ok" if ok else "failed",
            message="; ".join(m for m in (sg.message if sg.status != "ok" else "",
                                          dc.message if dc.status != "ok" else "") if m),
            text=(design.message + ". " + DESIGN_CHOICE + " The paper's proof (Lemma 1: the "
                  "pointwise bound |ε₁| ≤ ψ after a time τ) certifies α₀_paper = "
                  f"{sg.alpha_0:.4g} for this B; the dissipation bound — identity (10) gives "
                  "∫ε₁² dt ≤ ψ²/(2α), and only ẑ₂ is perturbed (by −2ε₁), so each band of W "
                  "between D_k and D_(k+1) costs δ_j/κ_j of that integral with κ_j = sup of the "
                  "growth constant g²/ℓ (capped at |ε₁| ≤ ψ) over the band — certifies α₀ = "
                  f"{dc.alpha_0:.4g}, no τ and no velocity bound R needed (the steps and their "
                  "tolerances are in the table 'argument'). " + dc.guarantee + "."))
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="semiglobal",
                             title="Theorem 2 made constructive: the design, a certified α₀",
                             status="failed", message=f"{type(exc).__name__}: {exc}",
                             data={"design": {"certified": False,
                                              "message": f"no verdict: {type(exc).__name__}: {exc}"}})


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


def validation_section(problem: Problem, law: FeedbackLaw, dc: DissipationCertificate, *,
                       alpha: float | None = None, quick: bool = False, samples: int | None = None,
                       seed: int = 0, paper: CellLyapunovCertificate | None = None) -> dict[str, Any]:
    """Validation of the certified α₀, the empirical thresholds and the figures.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    dc : DissipationCertificate
        The certificate whose α₀, ψ and W are validated.
    alpha : float or None, optional
        The design's α (drawn in the basin slice; default α₀).
    quick : bool, optional
        6 samples on the numpy path, horizon 30 r, no adversarial search, no basin slice.
    samples : int or None, optional
        Number of samples of B (default 6 quick, 1000 full).
    seed : int, optional
        The sampling seed.
    paper : CellLyapunovCertificate or None, optional
        The paper's chain's W (for its curve in the picture; default dc's W).

    Returns
    -------
    dict
        ``{"data": the validation's JSON (with ``empirical``: α_bounded, α_converged and their
        search records), "figures": {name: Figure}, "frontier": the picture's data}``.
    """
    cert = dc.lyapunov
    n = samples if samples is not None else (6 if quick else 1000)
    a0 = dc.alpha_0 if dc.alpha_0 > 0 else 1.0  # α₀ = 0 certifies every α > 0: validate at 1
    eng = "numpy" if quick else "auto"
    # quick: the numpy path (no kernel compilation), 6 samples on [0, 30 r]; full: the compiled
    # kernel, 1000 samples on T_c(α₀)
    data = validate(problem, law, alpha=a0, psi=dc.psi, cert=cert, samples=n, seed=seed,
                    engine=eng, t_final=30.0 * problem.r if quick else None)
    z0, zh0 = sample_B(problem, cert, dc.psi, n, seed)
    bc = bounded_check(problem, law, dc, a0, z0, zh0, engine=eng,
                       t_max=30.0 * problem.r if quick else None)
    data["bounded_for_all_t"] = {
        "bounded": int((bc["code"] == 1).sum()), "left_D_k+1": int((bc["code"] == 0).sum()),
        "undecided": int((bc["code"] == -1).sum()), "t_max": bc["t_max"],
        "rule": "peak of W ≤ c_out on [0, T], then the dissipation tail ‖ε(T)‖² < 2αΦ_rem(W(T))"}
    figures: dict[str, Any] = {}
    out: dict[str, Any] = {"data": data, "figures": figures}
    if quick:
        out["frontier"] = certified_vs_observed(problem, law, dc, paper=paper, psis_empirical=(),
                                                psis_certified=np.geomspace(0.25, 20, 41))
        out["frontier"]["note"] = "quick mode: certified curves only, no adversarial search"
        return out
    th = thresholds(problem, law, dc, alpha_hi=max(dc.alpha_0, 1.0), search=REPORT_SEARCH)
    ab, ac = th["alpha_bounded"], th["alpha_converged"]
    data["empirical"] = {
        "alpha_bounded": ab, "alpha_converged": ac,
        "alpha_empirical": ab,
        "ratio_alpha0_over_bounded": dc.alpha_0 / ab if ab else None,
        "bounded": {k: th["bounded"][k] for k in ("message", "search", "horizon_rule", "tried",
                                                  "horizons", "alpha_failing") if k in th["bounded"]},
        "converged": {k: th["converged"][k] for k in ("message", "search", "horizon_rule", "tried",
                                                      "horizons", "alpha_failing")
                      if k in th["converged"]},
        "note": ("adversarial search (random states of B, half on its boundary, then an evolution "
                 "strategy from the worst): a lower estimate of the worst case; 0 means the "
                 "property held at every α tried"),
    }
    wf = th["bounded"].get("worst_failing")
    if wf and th["bounded"].get("alpha_failing"):
        figures["semiglobal_failure"] = _failure_figure(
            problem, law, cert, th["bounded"]["alpha_failing"],
            {"z0": wf["worst_z0"], "zhat0": wf["worst_zhat0"]}, 80.0 * problem.r)
    fr = certified_vs_observed(problem, law, dc, paper=paper, psis_empirical=(1.0, 5.0),
                               search=REPORT_SEARCH,
                               psis_certified=np.geomspace(0.25, 20, 41))
    fr["empirical"].append({"psi": dc.psi, "alpha_0": dc.alpha_0, "alpha_bounded": ab,
                            "alpha_converged": ac, "tried_bounded": th["bounded"]["tried"],
                            "tried_converged": th["converged"]["tried"],
                            "search": th["bounded"]["search"]})
    fr["empirical"].sort(key=lambda e: e["psi"])
    out["frontier"] = fr
    design_alpha = a0 if alpha is None else float(alpha)
    alphas = sorted({a0 / 8, a0 / 2, a0, design_alpha})
    bs = basin_slice(problem, law, cert, alphas, psi=dc.psi, n_grid=31)
    figures["semiglobal_basin"] = _basin_figure(bs, cert)
    data["basin"] = {"alphas": alphas,
                     "fraction_ok": [float(np.sum(g == 0) / max(np.sum(np.isfinite(g)), 1))
                                     for g in bs["outcomes"]],
                     "points": int(np.sum(np.isfinite(bs["outcomes"][0]))),
                     "t_final": bs["t_final"]}
    return out
