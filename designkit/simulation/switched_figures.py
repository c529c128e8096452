"""The figures of a switched Kalman-like run: trajectory, monitor and phases, convergence.

The three panels of the authors' script (Figures traj, gram, norm): the plane (z_i, z_j) with the
observer dashed and the switching points marked; λ_min(G(t)) with g_min and the phases; |z|² and
|ε|² on a log scale.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from designkit.simulation.switched import SwitchedResult

__all__ = ["draw_switched"]


def draw_switched(result: SwitchedResult, g_min: float, k: int = 0, indices: tuple[int, int] = (0, 1),
                  title: str = "") -> Any:
    """Draw trajectory k of a sampled switched run (``simulate_switched(..., sample_every=…)``).

    Parameters
    ----------
    result : SwitchedResult
        A result with samples.
    g_min : float
        The monitor's threshold (drawn).
    k : int
        The trajectory.
    indices : (int, int)
        The coordinates of the phase-plane panel.
    title : str
        A suptitle.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If the result has no samples.
    """
    if result.samples is None:
        raise ValueError("the result has no samples: run simulate_switched with sample_every > 0")
    import matplotlib  # lazy: matplotlib only when a figure is drawn

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    sm = result.samples
    t = sm["t"]
    keep = np.isfinite(t)
    t = t[keep]
    z, zh = sm["z"][k][keep], sm["zhat"][k][keep]
    lamG, phase = sm["lambda_G"][k][keep], sm["phase"][k][keep]
    fig = Figure(figsize=(13.0, 3.9), layout="constrained")
    a1, a2, a3 = fig.subplots(1, 3)
    i, j = indices
    a1.plot(z[:, i], z[:, j], "k-", lw=1, label="z(t)")
    a1.plot(zh[:, i], zh[:, j], "k-.", lw=1, label="ẑ(t)")
    for ts, kind in result.phases[k][1:]:
        q = int(np.argmin(np.abs(t - ts)))
        a1.plot(zh[q, i], zh[q, j], "o" if kind == "observation" else "d", mfc="none", mec="k", ms=6)
    a1.plot([], [], "o", mfc="none", mec="k", label="→ observation")
    a1.plot([], [], "d", mfc="none", mec="k", label="→ stabilization")
    a1.set_xlabel(f"z{i + 1}")
    a1.set_ylabel(f"z{j + 1}")
    a1.legend(fontsize=7)
    a1.set_title("trajectory and switches", fontsize=9)
    a2.semilogy(t, np.where(lamG > 0, lamG, np.nan), "k-", lw=1, label="λ_min(G(t))")
    a2.axhline(g_min, color="r", ls="--", lw=1, label=f"g_min = {g_min:g}")
    ymin = np.nanmin(np.where(lamG > 0, lamG, np.nan)) if np.any(lamG > 0) else g_min / 10
    a2.fill_between(t, ymin / 3, ymin / 2, where=phase == 0, color="tab:blue", alpha=0.6, step="post",
                    label="observation phase")
    a2.set_xlabel("t")
    a2.legend(fontsize=7, loc="lower right")
    a2.set_title("monitor (window Gramian) and phases", fontsize=9)
    a3.semilogy(t, np.sum(z * z, axis=1), "k-", lw=1, label="|z|²")
    a3.semilogy(t, np.sum((zh - z) ** 2, axis=1), "k-.", lw=1, label="|ε|²")
    a3.set_ylim(1e-15, None)
    a3.set_xlabel("t")
    a3.legend(fontsize=7)
    a3.set_title("convergence", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
