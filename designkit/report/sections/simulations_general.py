"""Report section ``"simulations"`` for a problem other than the drone: the loop (7) from a stated set.

Figure 2 of the paper is the drone's (its initial state (x, y, θ) = (3, 5, π/4) and ẑ(0) =
(−7, 5, 4) have no meaning for another problem), so it is "not applicable" here.  Instead the
coupled loop (7) — plant (5), the designed observer (6), the law λ(ẑ_F) — is integrated from a
stated set of initial states: z_F(0) on the level V = c/2 of the law's certified region
{V = δz'P_λδz ≤ c} (or, without one, on the circle of radius ``DEFAULT_RADIUS`` around z*_F) in
``N_STATES`` directions, the other coordinates from the embedding (on the invariant manifold) or
at z*, and ẑ(0) = z(0) + ε(0) with ‖ε(0)‖ = ``EPS_FRACTION`` of that radius in a different
direction for each state.  Convergence is measured: ‖z(T) − z*‖ and ‖ε(T)‖ at the horizon.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from designkit.certificates.centre_region import REGION_KIND as CENTRE_REGION_KIND
from designkit.certificates.general import full_state, law_region
from designkit.certificates.local import coupled_local_stability
from designkit.claims import timed_check
from designkit.feedback.law import FeedbackLaw
from designkit.report.context import ReportContext
from designkit.sections import SectionResult
from designkit.simulation import simulate_loop
from designkit.systems import Problem

__all__ = ["section", "horizon", "initial_states", "draw_trajectories", "N_STATES", "EPS_FRACTION",
           "DEFAULT_RADIUS", "CONVERGENCE_TOL", "WEAK_FOCUS_MARGIN", "weak_focus_decay"]

TITLE = "Simulations of the coupled loop (7) from the certified region"
N_STATES = 8
EPS_FRACTION = 0.5
DEFAULT_RADIUS = 0.5
CONVERGENCE_TOL = 1e-3
WEAK_FOCUS_MARGIN = 2.0


def weak_focus_decay(law: FeedbackLaw, dF0: np.ndarray, dF_mid: np.ndarray, dFT: np.ndarray,
                     T: float) -> dict[str, Any] | None:
    """The centre case's convergence test: the decay law of the certified weak focus.

    At a weak focus (a target at an input bound, the linearization of (9) a rotation) no
    trajectory reaches a fixed tolerance in a time independent of its start: with the centre
    certificate's V₂ = δ'Pδ and V̇ = c₄V₂² + O(|δ|⁵) (c₄ < 0,
    :mod:`designkit.certificates.centre_region`), V₂(t) ≈ V₂(0)/(1 − c₄V₂(0)t), an algebraic decay
    (|δ| ~ t^{−1/2}).  What is measured instead of ‖z(T) − z*‖ < tol is that law, within the
    factor :data:`WEAK_FOCUS_MARGIN` (it absorbs the O(|δ|⁵) terms and the transient while ε
    decays): V₂(δ(T)) ≤ margin·V₂(δ(0))/(1 − c₄V₂(δ(0))T), and V₂ still decreasing
    (V₂(δ(T)) < V₂(δ(T/2))).  It is an observed property of the runs, not a certificate.

    Parameters
    ----------
    law : FeedbackLaw
        The law, carrying its centre-case certificate (``law.certificate["certified_region"]``).
    dF0, dF_mid, dFT : (N, 2) ndarray
        δ = z_F − z*_F of the plant at t = 0, T/2 and T.
    T : float
        The horizon.

    Returns
    -------
    dict or None
        ``ok`` (per trajectory), ``V2_0``, ``V2_T``, ``V2_predicted``, ``c4``; None when the law
        has no centre-case certificate.
    """
    cert = law.certificate if isinstance(law.certificate, dict) else {}
    reg = cert.get("certified_region")
    if not isinstance(reg, dict) or reg.get("kind") != CENTRE_REGION_KIND:
        return None
    try:
        P = np.array(reg["P_V2"], float).reshape(2, 2)
        c4 = float(reg["c4_float"])
    except (KeyError, TypeError, ValueError):
        return None
    if not (math.isfinite(c4) and c4 < 0):
        return None

    def v2(d: np.ndarray) -> np.ndarray:
        return np.einsum("ni,ij,nj->n", d, P, d)

    V0, Vm, VT = v2(dF0), v2(dF_mid), v2(dFT)
    pred = V0 / (1.0 - c4 * V0 * T)
    ok = (VT <= WEAK_FOCUS_MARGIN * pred) & (VT < Vm)
    return {"ok": ok, "V2_0": V0, "V2_T": VT, "V2_predicted": pred, "c4": c4}






def initial_states(problem: Problem, law: FeedbackLaw, n: int = N_STATES) -> dict[str, Any]:
    """The stated set of initial states (module docstring): z(0), ẑ(0) and how they were chosen.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law (its certified region, if any).
    n : int, optional
        Number of initial states.

    Returns
    -------
    dict
        ``z0`` (n, dim), ``zhat0`` (n, dim), ``radius`` (of z_F(0) − z*_F, per state),
        ``eps_norm``, ``set`` (the description in words), ``region`` (the law's, or None).
    """
    F = list(problem.feedback_indices)
    reg = law_region(law)
    th = 2 * np.pi * (np.arange(n) + 0.5) / n
    dirs = np.stack([np.cos(th), np.sin(th)], axis=1)
    c0 = problem.z_target[F]
    if reg is not None:
        w, V = np.linalg.eigh(reg["P"])
        Pih = V @ np.diag(w ** -0.5) @ V.T
        pts = c0 + math.sqrt(reg["c"] / 2) * dirs @ Pih.T  # δz'Pδz = c/2 exactly
        desc = (f"z_F(0) on the level δz'Pδz = c/2 of the law's certified region (c = {reg['c']:.4g}), "
                f"{n} directions")
    else:
        pts = c0 + DEFAULT_RADIUS * dirs
        desc = (f"z_F(0) on the circle of radius {DEFAULT_RADIUS:g} around z*_F, {n} directions (the "
                "law states no quadratic region)")
    z0 = full_state(problem, pts)
    radius = np.linalg.norm(pts - c0, axis=1)
    rng = np.random.default_rng(0)
    e = rng.normal(size=z0.shape)
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    eps0 = EPS_FRACTION * radius[:, None] * e
    desc += (f"; ẑ(0) = z(0) + ε(0), ‖ε(0)‖ = {EPS_FRACTION:g}·‖z_F(0) − z*_F‖ in a random direction "
             "(seed 0)")
    return {"z0": z0, "zhat0": z0 + eps0, "radius": radius, "eps_norm": np.linalg.norm(eps0, axis=1),
            "set": desc, "region": None if reg is None else {k: np.asarray(v).tolist()
                                                             for k, v in reg.items()}}


def draw_trajectories(problem: Problem, t: Any, Z: Any, ZH: Any, U: Any,
                      title: str = "the coupled loop (7) from the stated initial set") -> Any:
    """Trajectories of (7) in the feedback coordinates, with ‖ε(t)‖ and u(t).

    Parameters
    ----------
    problem : Problem
        The problem (feedback coordinates, target, bounds).
    t : (m,) array or list of arrays
        Sample times (one grid for all trajectories, or one per trajectory).
    Z, ZH : (N, m, n) arrays or lists of (m_k, n) arrays
        Plant and observer states.
    U : (N, m) array or list of (m_k,) arrays
        u(ẑ_F) at the samples.
    title : str, optional
        What the trajectories are (the figure's title after the problem's name).

    Returns
    -------
    matplotlib.figure.Figure
        Three panels.
    """
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    N = len(Z)
    ts = list(t) if isinstance(t, list | tuple) else [np.asarray(t)] * N
    i, j = problem.feedback_indices[:2]
    names = [str(s) for s in problem.system.symbols]
    fig = Figure(figsize=(12, 3.9))
    ax0, ax1, ax2 = fig.subplots(1, 3)
    for k in range(N):
        col = f"C{k % 10}"
        zk, zhk = np.asarray(Z[k], float), np.asarray(ZH[k], float)
        ax0.plot(zk[:, i], zk[:, j], "-", color=col, lw=1.1)
        ax0.plot(zhk[:, i], zhk[:, j], "--", color=col, lw=0.8)
        ax0.plot(zk[0, i], zk[0, j], "o", color=col, ms=3)
        eps = np.linalg.norm(zhk - zk, axis=1)
        ax1.semilogy(ts[k], np.maximum(eps, 1e-16), "-", color=col, lw=0.9)
        ax2.plot(ts[k], np.asarray(U[k], float), "-", color=col, lw=0.9)
    ax0.plot(*problem.z_target[[i, j]], "k*", ms=10, label="target z*")
    ax0.set_xlabel(names[i])
    ax0.set_ylabel(names[j])
    ax0.set_title("plant z (solid), observer ẑ (dashed)", fontsize=9)
    ax0.legend(fontsize=7)
    ax1.set_xlabel("t")
    ax1.set_title("‖ε(t)‖ = ‖ẑ − z‖", fontsize=9)
    for bound in (problem.system.u_min, problem.system.u_max):
        ax2.axhline(bound, color="0.6", lw=0.8, ls=":")
    ax2.set_xlabel("t")
    ax2.set_title("input u(t) = λ(ẑ_F)", fontsize=9)
    fig.suptitle(f"{problem.name}: {title}", fontsize=10)
    fig.tight_layout()
    return fig


def horizon(ctx: ReportContext) -> tuple[float, str]:
    """The horizon T = 12/ρ, ρ the slower of the observer's and the coupled loop's decay rates.

    ρ = min(certified decay rate of A + u*B − KC, −max Re λ of the Jacobian of (7) at (z*, z*));
    e^{−12} ≈ 6·10⁻⁶, so a trajectory that follows its linearization ends well inside
    :data:`CONVERGENCE_TOL`.  T is clipped to [30, 1500]; without an exponential rate (the centre
    case) T = 60 (120 in a full report).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (the designed observer, the law).

    Returns
    -------
    (float, str)
        T and the rule in words.
    """
    rates = []
    d = ctx.observer_design
    if d is not None and d.decay_rate is not None and d.decay_rate > 0:
        rates.append(float(d.decay_rate))
    loc = coupled_local_stability(ctx.problem, ctx.law, np.asarray(ctx.observer.at(1.0)))
    if loc.kind == "exponential" and loc.rate:
        rates.append(float(loc.rate))
    else:
        T = 60.0 if ctx.quick else 120.0
        return T, (f"T = {T:g}: the coupled loop has no exponential rate at (z*, z*) "
                   f"({loc.kind or loc.status})")
    rho = min(rates)
    T = float(min(max(12.0 / rho, 30.0), 1500.0))
    return T, (f"T = 12/ρ clipped to [30, 1500], ρ = {rho:.4g} the slower of the observer's decay "
               "rate and the coupled loop's")


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"simulations"`` for a designed observer (module docstring).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, designed observer; quick: the numpy integrator); the
        horizon is :func:`horizon`'s.

    Returns
    -------
    SectionResult
        Key ``"simulations"``; ``"ok"`` when every trajectory was integrated (the convergence
        claim is shown but does not gate the verdict), ``"failed"`` with the message otherwise.
    """
    t0 = time.perf_counter()
    problem, law = ctx.problem, ctx.law
    try:
        init = initial_states(problem, law)
        T, why_T = horizon(ctx)
        t_eval = np.linspace(0.0, T, 1001 if ctx.quick else 2001)
        res = simulate_loop(ctx.loop, init["z0"], init["zhat0"], T, t_eval=t_eval,
                            stop_on_target=False, engine="numpy" if ctx.quick else "auto")
        F = list(problem.feedback_indices)
        Z, ZH = res.samples_z, res.samples_zhat
        U = np.asarray(law(ZH[:, :, F[0]], ZH[:, :, F[1]]), float)
        dist = np.linalg.norm(res.final_z - problem.z_target, axis=1)
        eps = np.linalg.norm(res.final_eps, axis=1)
        conv = (dist < CONVERGENCE_TOL) & (eps < CONVERGENCE_TOL)
        mid = Z.shape[1] // 2
        wf = (None if "no exponential rate" not in why_T else
              weak_focus_decay(law, Z[:, 0, F] - problem.feedback_target,
                               Z[:, mid, F] - problem.feedback_target,
                               res.final_z[:, F] - problem.feedback_target, T))
        if wf is not None:  # the centre case: the weak focus's algebraic decay law is the test
            conv = wf["ok"] & (eps < CONVERGENCE_TOL)
        u_in = bool(np.all((U >= problem.system.u_min - 1e-12) & (U <= problem.system.u_max + 1e-12)))
        data: dict[str, Any] = {
            "initial_set": init["set"], "region": init["region"], "horizon_rule": why_T,
            "z0": init["z0"].tolist(), "zhat0": init["zhat0"].tolist(),
            "eps0_norm": init["eps_norm"].tolist(), "t_final": T,
            "final_distance_to_target": dist.tolist(), "final_eps_norm": eps.tolist(),
            "converged": conv.tolist(), "n_converged": int(conv.sum()), "n": int(conv.size),
            "tolerance": CONVERGENCE_TOL, "u_within_bounds": u_in,
            "status_counts": res.counts(), "engine": res.engine,
            "weak_focus": None if wf is None else {
                "c4": wf["c4"], "margin": WEAK_FOCUS_MARGIN, "V2_0": wf["V2_0"].tolist(),
                "V2_T": wf["V2_T"].tolist(), "V2_predicted": wf["V2_predicted"].tolist(),
                "rule": ("centre case: V₂(δ(T)) ≤ margin·V₂(δ(0))/(1 − c₄V₂(δ(0))T) and V₂(δ(T)) < "
                         "V₂(δ(T/2)), with ‖ε(T)‖ < tol (the weak focus decays like t^(−1/2))")},
            "figure2": ("not applicable: Figure 2 is the drone's (initial state (x, y, θ) = "
                        "(3, 5, π/4), ẑ(0) = (−7, 5, 4)); this problem is simulated from the stated "
                        "set instead"),
        }

        def body() -> tuple[bool, dict[str, Any], float | None]:
            return (bool(conv.all() and u_in),
                    {"n_converged": int(conv.sum()), "n": int(conv.size), "tolerance": CONVERGENCE_TOL,
                     "max_final_distance": float(dist.max()), "max_final_eps": float(eps.max()),
                     "t_final": T, "u_within_bounds": u_in},
                    float(CONVERGENCE_TOL - max(dist.max(), eps.max())) if wf is None else
                    float(np.min(WEAK_FOCUS_MARGIN * wf["V2_predicted"] - wf["V2_T"])))

        statement = (
            f"From the stated set ({init['set']}) every trajectory of (7) converges: ‖z(T) − z*‖ and "
            f"‖ε(T)‖ < {CONVERGENCE_TOL:g} at T = {T:g}, with u within [u_min, u_max]" if wf is None else
            f"From the stated set ({init['set']}) every trajectory of (7) converges at the certified "
            f"weak focus's rate: V₂(δ(T)) ≤ {WEAK_FOCUS_MARGIN:g}·V₂(δ(0))/(1 − c₄V₂(δ(0))T) with "
            f"c₄ = {wf['c4']:.4g}, V₂ still decreasing, and ‖ε(T)‖ < {CONVERGENCE_TOL:g} at T = {T:g}, "
            "with u within [u_min, u_max]")
        claim = timed_check(
            "simulations_converge", statement,
            "designkit's simulator (DOP853/DOPRI5, per-trajectory step control), final states", "4",
            body)
        data["elapsed_s"] = time.perf_counter() - t0
        figs = {"trajectories": draw_trajectories(problem, res.t_eval, Z, ZH, U)}
        return SectionResult(
            key="simulations", title=TITLE, data=data, figures=figs, claims=[claim], status="ok",
            text=(f"{init['set']}. {int(conv.sum())} of {conv.size} trajectories "
                  + (f"reach ‖z − z*‖, ‖ε‖ < {CONVERGENCE_TOL:g} by T = {T:g}" if wf is None else
                     f"follow the weak focus's decay V₂ ≈ V₂(0)/(1 − c₄V₂(0)t) within a factor "
                     f"{WEAK_FOCUS_MARGIN:g} (c₄ = {wf['c4']:.4g}; |δ| ~ t^(−1/2), so a fixed "
                     f"tolerance is not the test) and have ‖ε‖ < {CONVERGENCE_TOL:g} by T = {T:g}")
                  + f" (largest final distance {dist.max():.3g}, "
                  f"largest final error {eps.max():.3g}). Figure 2 is the drone's and is not "
                  "applicable here."))
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="simulations", title=TITLE, status="failed",
                             message=f"{type(exc).__name__}: {exc}")
