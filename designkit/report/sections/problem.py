"""Report section ``"problem"``: the models (1)/(4), the system (5) and the target (z*, u*).

The checks that z* is an equilibrium of (5) at u* on the invariant manifold, with their
residuals; for the drone the target set 𝒯 of (2) as a figure.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from designkit.report.context import ReportContext
from designkit.report.sections.embedding import is_drone, model_data
from designkit.sections import SectionResult
from designkit.systems import Problem

__all__ = ["section"]


def _target_figure(problem: Problem) -> Any:
    """The target set 𝒯 of (2): the counter-clockwise circle of radius r = 1/u_max."""
    from matplotlib.figure import Figure

    r = problem.r
    fig = Figure(figsize=(4.0, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    th = np.linspace(0.0, 2.0 * np.pi, 361)
    ax.plot(r * np.sin(th), -r * np.cos(th), lw=2, label=r"target set $\mathcal{T}$ (2)")
    ax.plot([0.0], [0.0], "k+", ms=10, label="origin (measured distance)")
    for t0 in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        ax.annotate("", xy=(r * np.sin(t0 + 0.25), -r * np.cos(t0 + 0.25)),
                    xytext=(r * np.sin(t0), -r * np.cos(t0)),
                    arrowprops={"arrowstyle": "->", "color": "C0"})
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"counter-clockwise circle, r = 1/u_max = {r:g}")
    ax.legend(loc="upper right", fontsize=7)
    return fig


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"problem"``: models (1)/(4), the system (5), the target (z*, u*) and its checks.

    Checks, numerically with their residuals: A z* + u* B z* + b = 0 (max-norm) and the relations
    at z* (z* on the invariant manifold, e.g. 𝒵).  For the drone it records r = 1/u_max, the
    target set 𝒯 of (2) as a figure, and that the paper's printed z* = (r², −r, 0) is replaced by
    the true equilibrium (r², 0, −r).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs; only ``ctx.problem`` is read.

    Returns
    -------
    SectionResult
        Key ``"problem"``; status ``"failed"`` (with the message) when the target is not an
        equilibrium on the manifold or a computation raises.
    """
    problem = ctx.problem
    title = "Problem"
    try:
        sysm = problem.system
        zt = problem.z_target
        eq_res = float(np.max(np.abs(sysm.vector_field(zt, problem.u_target))))
        rel_res = sysm.relation_residuals(zt)
        rel_max = float(np.max(np.abs(rel_res))) if rel_res.size else 0.0
        tol = 1e-9 * max(1.0, float(np.max(np.abs(zt))))
        data: dict[str, Any] = {
            "name": problem.name,
            "parameters": dict(problem.parameters),
            "system": sysm.to_dict(),
            "z_target": zt.tolist(),
            "u_target": problem.u_target,
            "feedback_indices": list(problem.feedback_indices),
            "feedback_target": problem.feedback_target.tolist(),
            "equilibrium_residual": eq_res,
            "relation_residual_at_target": rel_max,
            "tolerance": tol,
            "target_is_equilibrium": eq_res <= tol,
            "target_on_manifold": rel_max <= tol,
            "original_model": model_data(problem.original),
            "embedded_model": model_data(problem.reduced),
        }
        figures: dict[str, Any] = {}
        text = (f"State-affine system of dimension n = {sysm.n} with p = {sysm.p} output(s), "
                f"u ∈ [{sysm.u_min:g}, {sysm.u_max:g}]; target z* = {np.round(zt, 12).tolist()} at "
                f"u* = {problem.u_target:g}.")
        if is_drone(problem):
            r = problem.r
            data["r"] = r
            data["paper_printed_target"] = [r * r, -r, 0.0]
            data["paper_printed_target_residual"] = float(np.max(np.abs(
                sysm.vector_field(np.array([r * r, -r, 0.0]), problem.u_target))))
            data["note"] = ("The paper prints z* = (r², −r, 0); the equilibrium of (5) at u = u_max on 𝒵 "
                            "is (r², 0, −r), i.e. (x̃, ỹ) = (0, −r).")
            figures["target_set"] = _target_figure(problem)
            text += " " + data["note"]
        ok = data["target_is_equilibrium"] and data["target_on_manifold"]
        return SectionResult(key="problem", title=title, data=data, figures=figures,
                             status="ok" if ok else "failed",
                             message="" if ok else "the target is not an equilibrium on the manifold",
                             text=text)
    except Exception as exc:
        return SectionResult(key="problem", title=title, status="failed",
                             message=f"{type(exc).__name__}: {exc}")
