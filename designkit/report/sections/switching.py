"""Report section ``"switching"``: output feedback at an unobservable target by switching.

For a planar plant with the norm output y = ‖x‖²/2 embedded as z = (x₁, x₂, y) (the built-in
``oscillator``: ẋ = J x + (0, 1) u), the target x = 0 is reached with u = 0, where the
observability matrix of (C, A + uB) has determinant u² = 0: the target is unobservable, the
hypothesis of the paper's Theorem 2 fails, and the paper's design (a constant gain, a smooth
law) is not what this section runs.  It runs Brivadis & Sacchelli's switching design
(:mod:`designkit.simulation.switching`) and separates

* what is **certified** — exactly, for every real u: the observer with L(u) = K₀ + uK₁ (for the
  oscillator (0, u, α)) has sym(A + uB − L(u)C) ≼ 0, so ‖ε‖ never increases, whatever the input
  (:meth:`~designkit.observers.input_affine.InputAffineObserver.dissipativity`);
* what is only **observed** — by simulation (DOP853, rtol = atol = 1e-10 per phase): the decrease
  of V = ‖x‖² + ‖x̂‖² from the authors' state over 1000 cycles with the decay rate of its upper
  envelope (an exponential and a power law fitted to the per-cycle maxima), and the behaviour over
  a stated random set of initial states.  Nothing here proves convergence.

For a problem that is not of this form the section is ``not applicable`` and says why.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from designkit.claims import ClaimResult
from designkit.report.context import ReportContext
from designkit.sections import SectionResult
from designkit.simulation.switching import (
    SwitchingDesign,
    SwitchingStudy,
    is_norm_output_problem,
    switching_study,
)
from designkit.systems import Problem

__all__ = ["section", "draw_switching_figures", "replaced_reason", "REPLACES"]

KEY = "switching"
TITLE = "Stabilization at an unobservable target by switching"

#: the stages of the constant-gain design (Theorem 2's chain) that do not apply where this
#: section's switching design is the design: a target that is unobservable at its own input.
REPLACES: dict[str, str] = {
    "feedback": "the stabilizing input is the switching design's u₂ = −K x̂, not a law of (9) on ẑ",
    "observer": "the observer is the input-affine L(u) = K₀ + uK₁ (certified in the switching section), "
                "not a constant gain K",
    "local_stability": "the loop is hybrid (phases, resets): there is no Jacobian of (7) at the target",
    "lyapunov": "no Lyapunov function of (9) is used: the stabilization phase's u₂ = −K x̂ is linear",
    "semiglobal": "Theorem 2 needs an observable target (for the oscillator det 𝒪(u) = u² vanishes at "
                  "u* = 0)",
    "simulations": "the paper's Figure 2 is the drone's; the switching section simulates this problem",
}


def replaced_reason(problem: Problem, key: str) -> str:
    """Why the stage ``key`` is not applicable to ``problem``, or "" when it applies.

    For a norm-output problem (:func:`~designkit.simulation.switching.is_norm_output_problem`)
    the switching design is the design, and the constant-gain stages of :data:`REPLACES` say why
    they do not apply.

    Parameters
    ----------
    problem : Problem
        The report's problem.
    key : str
        A stage key.

    Returns
    -------
    str
        The reason (empty when the stage applies).
    """
    if key not in REPLACES or not is_norm_output_problem(problem):
        return ""
    return (f"not applicable: the target of {problem.name!r} is unobservable at its input u* = 0 (y = ‖x‖²/2 "
            "does not see the direction of x when u = 0) and the design is the switching design (section "
            f"'switching'): {REPLACES[key]}")


def draw_switching_figures(study: SwitchingStudy, n_plane_cycles: int = 20,
                           n_error_cycles: int = 200) -> dict[str, Any]:
    """The section's figures: the plane, ‖ε‖ with the phase switches, the envelope with its fits.

    Parameters
    ----------
    study : SwitchingStudy
        A study from :func:`~designkit.simulation.switching.switching_study`.
    n_plane_cycles : int, optional
        Cycles of the authors' run drawn in the (x₁, x₂)-plane (the authors' Fig. 1).
    n_error_cycles : int, optional
        Cycles drawn in the ‖ε‖ figure (the authors' Fig. 2).

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``plane``, ``error``, ``envelope``.
    """
    import matplotlib  # lazy: matplotlib only when a figure is drawn

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    au, fit = study.authors, study.authors_fit
    spp = (au.t.size - 1) // len(au.phases)
    i, j = study.design.problem.feedback_indices
    figs: dict[str, Any] = {}

    fig = Figure(figsize=(6.0, 5.2), layout="constrained")
    ax = fig.subplots()
    m = 1 + 2 * n_plane_cycles * spp
    ax.plot(au.z[0, :m, i], au.z[0, :m, j], "-", color="k", lw=1.0, label="plant x(t)")
    ax.plot(au.zhat[0, :m, i], au.zhat[0, :m, j], "--", color="C1", lw=1.0, label="estimate x̂(t)")
    obs_ends = np.arange(spp, m, 2 * spp)
    stab_ends = np.arange(2 * spp, m, 2 * spp)
    ax.plot(au.z[0, obs_ends, i], au.z[0, obs_ends, j], "d", color="C0", ms=4,
            label="observation → stabilization")
    ax.plot(au.z[0, stab_ends, i], au.z[0, stab_ends, j], "o", mfc="none", color="C3", ms=4,
            label="stabilization → observation")
    ax.set_xlabel("x₁")
    ax.set_ylabel("x₂")
    ax.set_aspect("equal")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"authors' state, first {n_plane_cycles} cycles (T = {study.design.T:.4g})", fontsize=10)
    figs["plane"] = fig

    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.subplots()
    m = 1 + 2 * n_error_cycles * spp
    e = au.eps_norm[0]
    ax.semilogy(au.t[:m], e[:m], "-", color="k", lw=0.8, label="‖ε(t)‖ = ‖ẑ − z‖")
    ax.semilogy(au.t[obs_ends[obs_ends < m]], e[obs_ends[obs_ends < m]], "d", color="C0", ms=3,
                label="observation → stabilization")
    ax.set_xlabel("t")
    ax.set_ylabel("‖ε‖")
    ax.legend(fontsize=8)
    ax.set_title("the error never increases (certified); it decreases in the observation phases", fontsize=10)
    figs["error"] = fig

    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.subplots()
    tc, vm = fit.t_cycles, fit.v_max
    ax.loglog(tc, vm, ".", color="k", ms=2, label="authors' state: max of V over each cycle")
    sel = slice(fit.fitted_from, fit.fitted_to)
    ax.loglog(tc[sel], fit.predict(tc[sel]), "-", color="C3", lw=2.2, zorder=4,
              label=f"exponential fit: 10^({fit.intercept:.3g}) · {fit.factor_per_unit_time:.6f}^t")
    pw = fit.power_exponent
    lt = np.log10(tc[sel])
    pc = float(np.mean(np.log10(vm[sel]) - pw * lt))
    ax.loglog(tc[sel], 10 ** (pc + pw * lt), "--", color="C2", lw=2.2, zorder=4,
              label=f"power-law fit: t^{pw:.3f}")
    rr = study.random
    nr = len(rr.phases) // 2
    per = rr.V[:, 1:].reshape(rr.V.shape[0], nr, -1).max(axis=2)
    tcr = rr.t[1:].reshape(nr, -1)[:, -1]
    ax.loglog(tcr, np.nanmax(per, axis=0), "-", color="C0", lw=1.0, label="random set: worst cycle maximum")
    ax.loglog(tcr, np.nanmedian(per, axis=0), "-", color="C9", lw=1.0, label="random set: median")
    ax.set_xlabel("t (end of the cycle)")
    ax.set_ylabel("V = ‖x‖² + ‖x̂‖²")
    ax.legend(fontsize=7)
    ax.set_title("observed decay of the upper envelope (not certified)", fontsize=10)
    figs["envelope"] = fig
    return figs


def _claims(study: SwitchingStudy, dissip: ClaimResult) -> list[ClaimResult]:
    s = study.summary
    a, r = s["authors"], s["random"]
    fa = a["fit_V"]
    ok_a = (a["status"] == "horizon" and a["V_max_last_cycle"] <= 0.01 * a["V0"]
            and fa["slope_log10_per_time"] < 0 and a["max_abs_u"] < study.design.problem.u_max)
    q = r["worst_envelope"]["by_quarter"]
    ok_r = (r["counts"].get("horizon", 0) == r["n"] and r["fraction_envelope_decreasing"] >= 0.9
            and q[1] > q[2] > q[3] and not r["saturation_reached"])
    ok_e = r["fraction_eps_not_increased"] == 1.0 and a["eps_final"] <= a["eps0"]
    sim = "simulation (observed, not proved): shared batch simulator, DOP853 per phase, rtol = atol = 1e-10"
    return [
        dissip,
        ClaimResult(
            id="switching_observed_authors_state",
            statement=(f"OBSERVED: from x(0) = (1, 0), x̂(0) = (√2/2, √2/2) the per-cycle maximum of "
                       f"V = ‖x‖² + ‖x̂‖² falls from {fa['v_max_first']:.3g} to {a['V_max_last_cycle']:.3g} "
                       f"(≤ 1 % of V(0) = {a['V0']:.3g}) over {a['n_cycles']} cycles; fitted over the second "
                       f"half, log₁₀ slope {fa['slope_log10_per_time']:.3g} per unit time (rate "
                       f"{fa['rate']:.3g}), or a power law t^{fa['power_exponent']:.3g}; ‖u‖ ≤ "
                       f"{a['max_abs_u']:.3g} < u_max (no saturation)"),
            method=sim, status="PASS" if ok_a else "FAIL", evidence=a,
            margin=float(math.log10(0.01 * a["V0"] / a["V_max_last_cycle"])),
            section="Brivadis & Sacchelli, switching technique, Fig. 1–3"),
        ClaimResult(
            id="switching_observed_random_set",
            statement=(f"OBSERVED over {study.set_description}: every trajectory ran all cycles with "
                       f"‖u‖ ≤ {r['max_abs_u']:.3g} < u_max (no saturation); the set's worst cycle "
                       f"maximum of V "
                       f"falls quarter by quarter ({', '.join(f'{v:.3g}' for v in q)}; power law "
                       f"t^{r['worst_envelope']['power_exponent_second_half']:.3g} over the second half); "
                       f"for {100 * r['fraction_envelope_decreasing']:.1f} % of the trajectories (≥ 90 % "
                       f"required) the own envelope over the last quarter is below that over the second "
                       f"(ratio median {r['ratio_last_to_second_quarter']['median']:.3g}, max "
                       f"{r['ratio_last_to_second_quarter']['max']:.3g})"),
            method=sim, status="PASS" if ok_r else "FAIL", evidence=r,
            margin=float(r["fraction_envelope_decreasing"] - 0.9),
            section="Brivadis & Sacchelli, switching technique"),
        ClaimResult(
            id="switching_error_monotone_observed",
            statement=("OBSERVED (a consistency check of the certificate): ‖ε(t)‖ at the end of every "
                       "run is at most ‖ε(0)‖, for the authors' state and every state of the random set"),
            method=sim, status="PASS" if ok_e else "FAIL",
            evidence={"authors": [a["eps0"], a["eps_final"]],
                      "random_fraction": r["fraction_eps_not_increased"]},
            section="Brivadis & Sacchelli, switching technique"),
    ]


def section(ctx: ReportContext) -> SectionResult:
    """The switching design on a norm-output problem: certified dissipativity, observed convergence.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs; only ``ctx.problem`` and ``ctx.quick`` are read (the switching design
        has its own observer and inputs, not the report's law and α).

    Returns
    -------
    SectionResult
        ``not applicable`` (with the reason) for a problem that is not a planar plant with the
        norm output; otherwise the certified and observed claims, the summary under ``data`` and
        the three figures.
    """
    p = ctx.problem
    if not is_norm_output_problem(p):
        return SectionResult(
            key=KEY, title=TITLE, status="not applicable",
            message=(f"problem {p.name!r} is not a planar plant with the norm output y = ‖x‖²/2 embedded "
                     "as z = (x₁, x₂, y): the switching design of Brivadis & Sacchelli is not run"))
    design = SwitchingDesign.authors(p)
    dissip = design.observer.dissipativity_claim()
    if ctx.quick:
        study = switching_study(design, n_cycles=200, n_random=64, random_cycles=200)
    else:
        study = switching_study(design)
    claims = _claims(study, dissip)
    data = dict(study.summary)
    data["certified"] = {"observer_dissipative_every_u": dissip.evidence,
                         "statement": dissip.statement}
    data["observed"] = ["switching_observed_authors_state", "switching_observed_random_set",
                        "switching_error_monotone_observed"]
    data["not_claimed"] = (
        "Theorem 2 of the paper does not apply: its observer is a constant gain and its target must be "
        "observable, while here det 𝒪(u) = u² vanishes at the target input u* = 0. No convergence "
        "of the switching loop is certified; the decay rates are fits to simulated data.")
    data["phases_first"] = [{"t": t0, "kind": k} for t0, k in study.authors.phases[:6]]
    failed = [c.id for c in claims if c.status != "PASS"]
    return SectionResult(
        key=KEY, title=TITLE, data=data, figures=draw_switching_figures(study), claims=claims,
        status="ok",
        message=("" if not failed else f"claims not holding: {', '.join(failed)}"),
        text=("CERTIFIED (exact, for every u): the observer's error never grows. OBSERVED (simulation "
              "only): the state and the estimate decrease along the cycles, slowly — the upper envelope "
              "of V is better described by a power law than by an exponential. The paper's Theorem 2 "
              "is not claimed."))


def design_block(data: dict[str, Any], claims: list[ClaimResult]) -> dict[str, Any]:
    """``certificate.json``'s ``design`` when the switching design is the design (section ran).

    The design is *not* certified: only the observer's dissipativity is (exactly, for every u);
    the loop's convergence is observed in simulation, and no theorem of the paper applies.

    Parameters
    ----------
    data : dict
        The switching section's data.
    claims : list of ClaimResult
        Its claims.

    Returns
    -------
    dict
        ``certified`` (False), ``kind`` (``"switching"``), ``message``, ``certified_parts``,
        ``observed``, ``not_claimed``, ``claims`` (id and status).
    """
    st = {c.id: c.status for c in claims}
    dis = st.get("observer_dissipative_every_u") == "PASS"
    obs = [k for k in data.get("observed", []) if st.get(k) == "PASS"]
    return {
        "certified": False,
        "kind": "switching",
        "design": data.get("design"),
        "message": ("the switching design (Brivadis & Sacchelli): the observer's dissipativity for every u "
                    + ("is certified exactly" if dis else "is NOT certified")
                    + f"; the loop's convergence is only observed in simulation ({len(obs)} of "
                    f"{len(data.get('observed', []))} observed claims hold), not certified — no theorem here "
                    "applies (Theorem 2 needs an observable target)"),
        "certified_parts": ["observer_dissipative_every_u"] if dis else [],
        "observed": list(data.get("observed", [])),
        "not_claimed": data.get("not_claimed", ""),
        "claims": [{"id": c.id, "status": c.status} for c in claims],
    }
