"""Report section ``"feedback"`` for a problem other than the drone: the law λ(ẑ_F) of (9).

The law's formula (its sympy view), smoothness, where it came from, the bounds
u_min ≤ λ ≤ u_max checked on a dense grid around z*_F and at random points, λ(z*_F) = u*, and u
over the feedback plane with trajectories of the feedback system (9) from the simulator.  The
law's stability certificate (its region) is the Lyapunov section's, re-verified there.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from designkit.certificates.general import full_state, law_region
from designkit.claims import timed_check
from designkit.feedback.law import FeedbackLaw
from designkit.report.context import ReportContext
from designkit.sections import SectionResult
from designkit.simulation import simulate_feedback_batch
from designkit.systems import Problem

__all__ = ["section", "law_u_min", "plane_half_width", "bounds_check"]

TITLE = "Feedback law for (9)"


def law_u_min(law: FeedbackLaw, problem: Problem) -> float:
    """The law's lower input bound (its ``u_min``; laws without one are bounded by −u_max).

    Parameters
    ----------
    law : FeedbackLaw
        The law.
    problem : Problem
        The problem (unused when the law states its bound).

    Returns
    -------
    float
        u_min of the law.
    """
    v = getattr(law, "u_min", None)
    return float(-law.u_max if v is None else v)


def plane_half_width(problem: Problem, law: FeedbackLaw) -> float:
    """Half-width of the plotted/checked square around z*_F: 1.5 × the region's extent, else 2.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law (its certified region, if any).

    Returns
    -------
    float
        L > 0.
    """
    reg = law_region(law)
    if reg is None:
        return 2.0
    return 1.5 * math.sqrt(reg["c"] / float(np.min(np.linalg.eigvalsh(reg["P"]))))


def bounds_check(problem: Problem, law: FeedbackLaw, L: float, n_grid: int = 201,
                 n_random: int = 2000) -> dict[str, Any]:
    """u_min ≤ λ ≤ u_max on a grid and random points of [z*_F ± 10 L]², λ(z*_F) = u*, finiteness.

    Parameters
    ----------
    problem : Problem
        The problem (bounds, target).
    law : FeedbackLaw
        The law.
    L : float
        The region's half-width (the check covers 10 L).
    n_grid : int, optional
        Grid points per axis.
    n_random : int, optional
        Random points (seed 0).

    Returns
    -------
    dict
        ``ok``, ``min_u``, ``max_u``, ``u_at_target``, ``n_points``, ``messages``.
    """
    s = problem.system
    F = list(problem.feedback_indices)
    c = problem.z_target[F]
    W = 10.0 * L
    g = np.linspace(-W, W, n_grid)
    X, Y = np.meshgrid(c[0] + g, c[1] + g)
    R = np.random.default_rng(0).uniform(-W, W, size=(2, n_random))
    xs = np.concatenate([X.ravel(), c[0] + R[0]])
    ys = np.concatenate([Y.ravel(), c[1] + R[1]])
    u = np.asarray(law(xs, ys), float)
    msgs = []
    ok = bool(np.all(np.isfinite(u)))
    if not ok:
        msgs.append(f"{int(np.sum(~np.isfinite(u)))} non-finite values of u")
    tol = 1e-12 * max(1.0, abs(s.u_min), abs(s.u_max))
    lo, hi = float(np.nanmin(u)), float(np.nanmax(u))
    if lo < s.u_min - tol or hi > s.u_max + tol:
        ok = False
        msgs.append(f"u leaves [{s.u_min:g}, {s.u_max:g}]: range [{lo:.6g}, {hi:.6g}]")
    ut = float(law(c[0], c[1]))
    if abs(ut - problem.u_target) > 1e-9 * max(1.0, abs(problem.u_target)):
        ok = False
        msgs.append(f"λ(z*_F) = {ut:.12g} differs from u* = {problem.u_target:g}")
    return {"ok": ok, "min_u": lo, "max_u": hi, "u_at_target": ut, "n_points": int(xs.size),
            "half_width": W, "messages": msgs}


def _figure(problem: Problem, law: FeedbackLaw, L: float, quick: bool) -> Any:
    """λ over the feedback plane with trajectories of (9)."""
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    s = problem.system
    F = list(problem.feedback_indices)
    c = problem.z_target[F]
    W = 2.0 * L
    g = np.linspace(-W, W, 121 if quick else 201)
    X, Y = np.meshgrid(c[0] + g, c[1] + g)
    U = np.asarray(law(X, Y), float)
    fig = Figure(figsize=(6.2, 5.0))
    ax = fig.add_subplot(1, 1, 1)
    cs = ax.contourf(X, Y, U, levels=np.linspace(s.u_min, s.u_max, 21), cmap="coolwarm")
    fig.colorbar(cs, ax=ax, label="u = λ(z_F)")
    reg = law_region(law)
    if reg is not None:
        th = np.linspace(0, 2 * np.pi, 300)
        w, V = np.linalg.eigh(reg["P"])
        ell = c + (math.sqrt(reg["c"]) * np.stack([np.cos(th), np.sin(th)], 1)) @ (
            V @ np.diag(w ** -0.5) @ V.T).T
        ax.plot(ell[:, 0], ell[:, 1], "k-", lw=1.2, label="certified region δz'Pδz = c")
    th0 = 2 * np.pi * (np.arange(6) + 0.25) / 6
    starts = c + 0.9 * L / 1.5 * np.stack([np.cos(th0), np.sin(th0)], 1)
    try:
        z0 = full_state(problem, starts)
        t_eval = np.linspace(0, 30.0, 600)
        res = simulate_feedback_batch(problem, law, z0=z0, t_final=30.0, t_eval=t_eval,
                                      stop_on_target=False, engine="numpy" if quick else "auto")
        for k in range(len(starts)):
            p = res.samples_z[k][:, F]
            ax.plot(p[:, 0], p[:, 1], "k-", lw=0.8)
            ax.plot(p[0, 0], p[0, 1], "ko", ms=3)
    except ValueError:  # no manifold embedding for z(0): the plane alone
        pass
    ax.plot([c[0]], [c[1]], "y*", ms=12, label="target z*_F")
    names = [str(v) for v in s.symbols]
    ax.set_xlim(c[0] - W, c[0] + W)
    ax.set_ylim(c[1] - W, c[1] + W)
    ax.set_xlabel(names[F[0]])
    ax.set_ylabel(names[F[1]])
    ax.set_title(f"u = λ(z_F) over the feedback plane, trajectories of (9)\n{law.name}", fontsize=8)
    ax.legend(loc="upper right", fontsize=7)
    return fig


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"feedback"`` for any problem (module docstring).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, quick).

    Returns
    -------
    SectionResult
        Key ``"feedback"``; ``"ok"`` when the bounds and λ(z*_F) = u* check, ``"failed"`` with
        the message otherwise.
    """
    problem, law = ctx.problem, ctx.law
    try:
        L = plane_half_width(problem, law)
        chk = bounds_check(problem, law, L, n_grid=101 if ctx.quick else 201)
        try:
            expr = law.sympy()
        except Exception:  # noqa: BLE001 - a law without a usable sympy view
            expr = None
        data: dict[str, Any] = {
            "law": law.to_dict() | {"certificate": None},
            "name": law.name, "kind": law.kind,
            "formula": str(expr) if expr is not None else law.name,
            "parameters": law.params,
            "smoothness": "C^inf" if math.isinf(law.smoothness) else f"C^{int(law.smoothness)}",
            "u_min": law_u_min(law, problem), "u_max": law.u_max,
            "bounds_check": chk,
            "certified_region": law_region(law) and {k: np.asarray(v).tolist()
                                                     for k, v in law_region(law).items()},
        }

        def body() -> tuple[bool, dict[str, Any], float | None]:
            s = problem.system
            return chk["ok"], chk, float(min(chk["min_u"] - s.u_min, s.u_max - chk["max_u"]))

        claim = timed_check(
            "law_within_bounds",
            f"The law stays within [u_min, u_max] = [{problem.system.u_min:g}, {problem.system.u_max:g}] "
            f"and λ(z*_F) = u* = {problem.u_target:g}",
            f"numpy view on a {101 if ctx.quick else 201}² grid and 2000 random points of "
            f"[z*_F ± {10 * L:.3g}]²; margin = distance of the range to the bounds", "2.2", body)
        figs = {"feedback_law": _figure(problem, law, L, ctx.quick)}
        return SectionResult(
            key="feedback", title=TITLE, data=data, figures=figs, claims=[claim],
            status="ok" if chk["ok"] else "failed", message="; ".join(chk["messages"]),
            text=(f"{law.name} ({data['smoothness']}): u = {data['formula']}. Within "
                  f"[{problem.system.u_min:g}, {problem.system.u_max:g}] on {chk['n_points']} points "
                  f"(range [{chk['min_u']:.4g}, {chk['max_u']:.4g}]), λ(z*_F) = {chk['u_at_target']:.6g}. "
                  "Its certificate is re-verified in the Lyapunov section."))
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="feedback", title=TITLE, status="failed",
                             message=f"{type(exc).__name__}: {exc}")
