"""Figures of one trajectory of (7) for a problem without a planar frame (x, y, θ).

The drone's trajectories are drawn in both frames by the report's Figure 2; any other problem is
drawn in the coordinates the feedback reads, (z_i, z_j) = ``problem.feedback_indices``: the plant
and the observer in that plane with the target (z_i*, z_j*), and the error ‖ε(t)‖ = ‖ẑ − z‖ and
the input u(t) against time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from designkit.systems import Problem

__all__ = ["draw_feedback_coordinates"]


def draw_feedback_coordinates(traj: Any, problem: Problem) -> Any:
    """Plot one trajectory in the feedback coordinates, with ‖ε(t)‖ and u(t).

    Parameters
    ----------
    traj : Trajectory
        One trajectory of (7) (``t``, ``z``, ``zhat``, ``u`` sampled on a grid), from
        :func:`designkit.simulation.simulate`.
    problem : Problem
        The problem it belongs to (its ``feedback_indices`` and target z*).

    Returns
    -------
    matplotlib.figure.Figure
        Three panels: (z_i, z_j) and (ẑ_i, ẑ_j) with the target; ‖ε(t)‖ (log scale); u(t)
        with the bounds.

    Raises
    ------
    ValueError
        If the trajectory's state dimension is not the problem's.
    """
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    z, zh = np.asarray(traj.z, float), np.asarray(traj.zhat, float)
    if z.ndim != 2 or z.shape[1] != problem.system.n:
        raise ValueError(f"the trajectory has states of shape {z.shape}; "
                         f"the problem has n = {problem.system.n}")
    i, j = problem.feedback_indices[:2]
    names = [str(s) for s in problem.system.symbols]
    fig = Figure(figsize=(12, 3.8))
    ax0, ax1, ax2 = fig.subplots(1, 3)
    ax0.plot(z[:, i], z[:, j], "k-", lw=1.2, label="plant z")
    ax0.plot(zh[:, i], zh[:, j], "C1--", lw=1.0, label="observer ẑ")
    ax0.plot(*problem.z_target[[i, j]], "r*", ms=10, label="target z*")
    ax0.set_xlabel(names[i])
    ax0.set_ylabel(names[j])
    ax0.set_title(f"feedback coordinates ({names[i]}, {names[j]})")
    ax0.legend(fontsize=8)
    eps = np.linalg.norm(zh - z, axis=1)
    ax1.semilogy(traj.t, np.maximum(eps, 1e-16), "C2-")
    ax1.set_xlabel("t")
    ax1.set_title("‖ε(t)‖ = ‖ẑ − z‖")
    ax2.plot(traj.t, traj.u, "C0-")
    for bound in (problem.system.u_min, problem.system.u_max):
        ax2.axhline(bound, color="0.6", lw=0.8, ls=":")
    ax2.set_xlabel("t")
    ax2.set_title("input u(t)")
    fig.suptitle(f"{problem.name}: one trajectory of (7)")
    fig.tight_layout()
    return fig
