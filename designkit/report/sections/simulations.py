"""Report section ``"simulations"``: the paper's Figure 2 reproduced, with its numbers.

Figure 2 of the paper (Section 4): the output-feedback loop (7) from (x₀, y₀, θ₀) = (3, 5, π/4)
and ẑ₀ = (−7, 5, 4), for α = 30 (left column) and α = 0.5 (right column); top row the drone (1)
in the (x, y)-plane, bottom row the moving frame (4) (x̃, ỹ) = (z₂, z₃) with the observer
(ẑ₂, ẑ₃) dashed; the points where u changes sign (the unobservable input u = 0 is crossed) are
marked.  :func:`figure2` and :func:`draw_figure2` are also what ``designkit simulate --plot`` and
``examples/figure2.py`` draw.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from designkit.claims import ClaimResult, timed_check
from designkit.feedback import maillot_law
from designkit.feedback.law import FeedbackLaw
from designkit.report.context import ReportContext
from designkit.report.sections import simulations_general
from designkit.sections import SectionResult
from designkit.simulation.basin import estimate_basin
from designkit.simulation.crossings import figure2_crossings
from designkit.simulation.engine import Trajectory, planar_frame, simulate
from designkit.systems import Problem

__all__ = ["section", "figure2", "draw_figure2", "draw_trajectories", "PAPER_X0", "PAPER_ZHAT0",
           "PAPER_ALPHAS"]

#: several trajectories of (7) in the feedback coordinates (any problem; ``designkit simulate --plot``)
draw_trajectories = simulations_general.draw_trajectories

PAPER_X0 = (3.0, 5.0, math.pi / 4)
PAPER_ZHAT0 = (-7.0, 5.0, 4.0)
PAPER_ALPHAS = (30.0, 0.5)


def draw_figure2(trajs: list[Trajectory], problem: Problem, alphas: tuple[float, ...]) -> Any:
    """Draw Figure 2 from simulated trajectories, one column per α.

    Parameters
    ----------
    trajs : list of Trajectory
        The trajectories of (7), one per α.
    problem : Problem
        The problem (target, feedback coordinates, the planar frame of (1) if any).
    alphas : tuple of float
        The α of each trajectory (column titles).

    Returns
    -------
    matplotlib.figure.Figure
        Top row the original frame (1) (or u(t) without one), bottom row the moving frame (4).
    """
    import matplotlib  # lazy: matplotlib only when a figure is drawn

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.2 * len(trajs), 9.0), layout="constrained")
    axes = fig.subplots(2, len(trajs), squeeze=False)
    r = problem.r
    frame = planar_frame(problem)
    i0, i1 = problem.feedback_indices
    circ = np.linspace(0, 2 * np.pi, 400)
    for col, (tr, a) in enumerate(zip(trajs, alphas, strict=True)):
        top, bot = axes[0, col], axes[1, col]
        zt = tr.u_zero_times
        if frame is not None and tr.x is not None:
            top.plot(tr.x, tr.y, "-", color="C0", lw=1.4, label="drone (x, y)")
            top.plot(tr.xhat, tr.yhat, "--", color="C1", lw=1.1, label="observer estimate")
            top.plot(
                r * np.cos(circ), r * np.sin(circ), ":", color="k", lw=1.0, label=f"target circle r = {r:g}"
            )
            top.plot([tr.x[0]], [tr.y[0]], "o", color="C0", ms=5)
            if zt.size:
                top.plot(
                    np.interp(zt, tr.t, tr.x),
                    np.interp(zt, tr.t, tr.y),
                    "x",
                    color="C3",
                    ms=7,
                    label="u changes sign",
                )
            top.set_xlabel("x")
            top.set_ylabel("y")
            top.set_aspect("equal", adjustable="datalim")
        else:
            top.plot(tr.t, tr.u, color="C0")
            top.set_xlabel("t")
            top.set_ylabel("u")
        top.set_title(f"α = {a:g}: original frame")
        top.legend(fontsize=7, loc="best")
        bot.plot(tr.z[:, i0], tr.z[:, i1], "-", color="C0", lw=1.4, label="state (z₂, z₃) = (x̃, ỹ)")
        bot.plot(tr.zhat[:, i0], tr.zhat[:, i1], "--", color="C1", lw=1.1, label="observer (ẑ₂, ẑ₃)")
        tgt = problem.feedback_target
        bot.plot([tgt[0]], [tgt[1]], "*", color="k", ms=10, label="target (0, −r)")
        if zt.size:
            bot.plot(
                np.interp(zt, tr.t, tr.zhat[:, i0]),
                np.interp(zt, tr.t, tr.zhat[:, i1]),
                "x",
                color="C3",
                ms=7,
                label="u changes sign",
            )
        bot.set_xlabel("x̃")
        bot.set_ylabel("ỹ")
        bot.set_title(f"α = {a:g}: moving frame (4)")
        bot.set_aspect("equal", adjustable="datalim")
        bot.legend(fontsize=7, loc="best")
        if not zt.size:
            bot.text(
                0.02, 0.02, "u does not change sign on this trajectory", transform=bot.transAxes, fontsize=7
            )
    return fig


def figure2(
    problem: Problem,
    law: FeedbackLaw,
    *,
    alphas: tuple[float, ...] = PAPER_ALPHAS,
    t_final: float = 60.0,
    n_points: int = 3001,
    x0: tuple[float, float, float] = PAPER_X0,
    zhat0: tuple[float, float, float] = PAPER_ZHAT0,
    **kwargs: Any,
) -> tuple[Any, list[Trajectory]]:
    """Simulate and draw Figure 2 of the paper (Section 4).

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law of (7).
    alphas : tuple of float, optional
        The observer gains α, one column each (the paper: 30 and 0.5).
    t_final : float, optional
        The horizon.
    n_points : int, optional
        Number of dense-output samples per trajectory.
    x0 : tuple of float, optional
        The drone's initial (x, y, θ) of (1).
    zhat0 : tuple of float, optional
        The observer's initial ẑ(0).
    **kwargs
        Passed to :func:`designkit.simulation.simulate`.

    Returns
    -------
    tuple
        (matplotlib Figure, the trajectories, one per α).
    """
    trajs = [
        simulate(problem, law, a, x0=x0, zhat0=zhat0, t_final=t_final, n_points=n_points, **kwargs)
        for a in alphas
    ]
    return draw_figure2(trajs, problem, tuple(alphas)), trajs


def _traj_data(tr: Trajectory) -> dict[str, Any]:
    """The numbers of one Figure-2 trajectory (final states, sign changes of u, step counts)."""
    zt = tr.u_zero_times
    return {
        "alpha": tr.alpha,
        "status": tr.status,
        "t_final": tr.t_end,
        "final_z": tr.final_z.tolist(),
        "final_zhat": tr.final_zhat.tolist(),
        "final_xy_theta": (None if tr.x is None else [float(tr.x[-1]), float(tr.y[-1]), float(tr.theta[-1])]),
        "time_to_target": tr.time_to_target,
        "max_eps": tr.max_eps,
        "final_eps_norm": float(np.linalg.norm(tr.final_zhat - tr.final_z)),
        "n_u_sign_changes": tr.n_sign_changes,
        "u_zero_times": [float(v) for v in zt],
        "min_u": float(np.min(tr.u)),
        "n_accepted_steps": tr.n_accepted,
        "n_rejected_steps": tr.n_rejected,
        "n_stiff_steps": tr.n_stiff,
        "engine": tr.engine,
    }


def _identity10_claim(trajs: list[Trajectory]) -> ClaimResult:
    """‖ε(t)‖ is non-increasing along the simulated loop, as identity (10) requires."""

    def body() -> tuple[bool, dict[str, Any], float | None]:
        worst = 0.0
        per = {}
        for tr in trajs:
            e = np.linalg.norm(tr.eps, axis=1)
            inc = float(np.max(np.diff(e) / np.maximum(1.0, e[:-1])))
            per[f"alpha={tr.alpha:g}"] = inc
            worst = max(worst, inc)
        tol = 1e-7
        return (
            worst <= tol,
            {
                "max_relative_increase_of_norm_eps": per,
                "tolerance": tol,
                "samples": int(sum(tr.t.size for tr in trajs)),
            },
            tol - worst,
        )

    return timed_check(
        "simulation_identity_10",
        "Along (7) (no noise) ‖ε‖ never increases: d/dt ‖ε‖² = −2α ε₁² ≤ 0 (identity (10)).",
        "DOPRI5 simulation of Figure 2's trajectories, ‖ε‖ on the dense-output grid; tolerance 1e-7 "
        "relative to max(1, ‖ε‖) (integration error at the default tolerances).",
        "3.1 (10), 4",
        body,
    )


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"simulations"``: Figure 2 (α = 30 and α = 0.5) and a sampled basin at ``ctx.alpha``.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, α, quick: horizon 40 instead of 60, 256 basin samples
        instead of 2048).

    Returns
    -------
    SectionResult
        Key ``"simulations"``; status ``"failed"`` with the message when the identity-(10) check
        along the trajectories fails or a simulation raises.
    """
    if ctx.is_designed:  # another problem than the drone: the loop from a stated set, no Figure 2
        return simulations_general.section(ctx)
    problem, law, alpha, quick = ctx.problem, ctx.law, ctx.alpha, ctx.quick
    t0 = time.perf_counter()
    title = "Simulations of the output-feedback loop (Figure 2)"
    try:
        t_final = 40.0 if quick else 60.0
        fig, trajs = figure2(problem, law, t_final=t_final, n_points=1201 if quick else 3001)
        data: dict[str, Any] = {
            "status": "ok",
            "x0": list(PAPER_X0),
            "zhat0": list(PAPER_ZHAT0),
            "law": law.to_dict(),
            "figure2": [_traj_data(tr) for tr in trajs],
            "note": (
                "Figure 2 uses the problem's target z* = "
                + str(problem.z_target.tolist())
                + " (the paper prints (r², −r, 0); see designkit.problems.drone)."
            ),
        }
        if min(float(np.min(tr.u)) for tr in trajs) > 0:
            data["note"] += (
                " With this law u stays positive on both trajectories, so u = 0 is never crossed"
                " (the paper's remark on inflexion points needs a law with u < 0 somewhere)."
            )
        claims = [_identity10_claim(trajs)]
        figures = {"figure2": fig}
        # Figure 2's u = 0 crossings: which law has them, and at which α (the paper gives no
        # parameters for the law of its reference [18]; a = 0.1, ε = 2 are designkit's)
        cross_laws = {"this report's law": law,
                      "law of [18], a = 0.1, ε = 2 (designkit's default)": maillot_law(problem),
                      "law of [18], a = −1, ε = 2": maillot_law(problem, a=-1.0)}
        if quick:
            cross_laws = {k: v for k, v in cross_laws.items() if "−1" in k}
        rec = figure2_crossings(problem, cross_laws, alphas=(0.5,) if quick else (30.0, 10.0, 3.0,
                                                                                  1.0, 0.5),
                                t_final=t_final, n_points=1201 if quick else 6001,
                                engine="numpy" if quick else "auto")
        data["u_zero_crossings"] = {
            "x0": list(PAPER_X0), "zhat0": list(PAPER_ZHAT0), "t_final": t_final,
            "records": [{k: r[k] for k in ("law", "alpha", "n_sign_changes", "u_zero_times", "u_min",
                                            "crosses")} for r in rec],
            "crossing_alphas": {lbl: [r["alpha"] for r in rec if r["law"] == lbl and r["crosses"]]
                                for lbl in cross_laws},
        }
        if not quick:
            fig_c, _ = figure2(problem, maillot_law(problem, a=-1.0), t_final=t_final, n_points=3001)
            figures["figure2_law_with_crossings"] = fig_c
        nb = 256 if quick else 2048
        # DOPRI5 like the figure above (one compiled kernel per loop on a cold start; see
        # designkit.report.sections.feedback)
        stats, _ = estimate_basin(
            problem, law, float(alpha), n=nb, t_final=100.0, seed=0, target_tol=0.25, eps_tol=0.25,
            method="dopri5",
        )
        bd = stats.to_dict()
        bd.pop("alpha", None)
        data["basin"] = {
            "alpha": float(alpha),
            "sample": "(x̃, ỹ) uniform in [−10, 10]², ẑ = z + N(0, 3²)",
            "target_tol": 0.25,
            "eps_tol": 0.25,
            **bd,
        }
        data["elapsed_s"] = time.perf_counter() - t0
        status = "ok" if all(c.passed for c in claims) else "failed"
        return SectionResult(
            key="simulations",
            title=title,
            data=data,
            figures=figures,
            claims=claims,
            status=status,
            message="" if status == "ok" else "identity (10) check failed",
            text=(
                "Figure 2 of the paper reproduced with designkit's simulator (DOPRI5, "
                "per-trajectory step control, dense output). Plain: the drone; dashed: the "
                "observer. Crosses mark sign changes of u. The paper says u = 0 is crossed at "
                "inflexion points, with the law of its reference [18], whose parameters it does "
                "not give: with a > 0 (designkit's default a = 0.1, ε = 2) that law keeps "
                "u ∈ [a, u_max] and can never cross u = 0; the same family with a = −1 crosses it "
                "from Figure 2's initial state for the α listed in u_zero_crossings (the second "
                "figure: α = 30 without, α = 0.5 with crossings)."
            ),
        )
    except Exception as exc:  # the report stage never raises
        return SectionResult(
            key="simulations",
            title=title,
            data={"status": "failed", "error": str(exc)},
            status="failed",
            message=f"{type(exc).__name__}: {exc}",
        )
