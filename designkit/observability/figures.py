"""Figures of the observability section: Figure 1 of the paper and λ_min of the Gramian along u(t)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from designkit.observability.gramian import SlidingGramian
from designkit.observability.pairs import IndistinguishablePair

__all__ = ["InputTrace", "figure1", "gramian_figure"]


class InputTrace(Protocol):
    """An input u(t) sampled along a trajectory, e.g. the closed loop (7) of the analysis stage.

    Attributes
    ----------
    t : (m,) ndarray
        Sample times.
    u : (m,) ndarray
        The input at the sample times.
    """

    t: np.ndarray
    u: np.ndarray

    def zero_crossings(self) -> np.ndarray:
        """Times where u(t) changes sign (the observability singularity u = 0)."""
        ...


def _new_figure(ncols: int, width: float, height: float) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(1, ncols) if ncols > 1 else [fig.subplots(1, 1)]
    return fig, axes


def figure1(pairs: Sequence[IndistinguishablePair]) -> Any:
    """Figure 1: two straight trajectories with the same ρ²(t), the rotated pair, and |Δρ²|(t).

    Left: the reflection pair of (1) under u ≡ 0 (plain and dashed), mirror images across the
    line through the target along the heading.  Middle: the rotation pair under a turning input.
    Right: |ρ²ᵃ(t) − ρ²ᵇ(t)| on a log scale for every pair (round-off level).

    Parameters
    ----------
    pairs : sequence of IndistinguishablePair
        The simulated pairs, e.g. :func:`~designkit.observability.figure1_pairs`; a pair is
        drawn in the left/middle panel when its name is the reflection/rotation pair's.

    Returns
    -------
    matplotlib.figure.Figure
        The three-panel figure.
    """
    by_name = {p.name: p for p in pairs}
    fig, (ax0, ax1, ax2) = _new_figure(3, 13.0, 4.2)
    refl = by_name.get("reflection (1), u ≡ 0")
    if refl is not None:
        sa, sb = refl.simulation.states_a, refl.simulation.states_b
        th = refl.x0_a[2]
        ext = 1.2 * max(np.abs(sa[:, :2]).max(), np.abs(sb[:, :2]).max())
        ax0.plot([-ext * np.cos(th), ext * np.cos(th)], [-ext * np.sin(th), ext * np.sin(th)],
                 ":", color="0.6", lw=1, label="heading line through 0")
        ax0.plot(sa[:, 0], sa[:, 1], "-", color="C0", lw=2, label="trajectory a")
        ax0.plot(sb[:, 0], sb[:, 1], "--", color="C1", lw=2, label="trajectory b (mirror)")
        ax0.plot(sa[0, 0], sa[0, 1], "o", color="C0")
        ax0.plot(sb[0, 0], sb[0, 1], "o", color="C1")
    ax0.plot(0, 0, "k*", ms=10, label="target (origin)")
    ax0.set_title("u ≡ 0: reflection, same ρ²(t)")
    rot = by_name.get("rotation")
    if rot is not None:
        sa, sb = rot.simulation.states_a, rot.simulation.states_b
        ax1.plot(sa[:, 0], sa[:, 1], "-", color="C0", lw=2, label="trajectory a")
        ax1.plot(sb[:, 0], sb[:, 1], "--", color="C2", lw=2, label="rotated by φ")
        ax1.plot(sa[0, 0], sa[0, 1], "o", color="C0")
        ax1.plot(sb[0, 0], sb[0, 1], "o", color="C2")
        ax1.set_title(f"rotation, {rot.input_description}")
    ax1.plot(0, 0, "k*", ms=10)
    for ax in (ax0, ax1):
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.legend(loc="best", fontsize=8)
    floor = 1e-17
    for k, p in enumerate(pairs):
        d = np.abs(p.simulation.output_a - p.simulation.output_b)
        ax2.semilogy(p.simulation.t, np.maximum(d, floor), color=f"C{k}", lw=1, label=p.name)
    ax2.set_xlabel("t")
    ax2.set_ylabel("|ρ²_a(t) − ρ²_b(t)|")
    ax2.set_title("output difference (DOP853, tol 1e-12)")
    ax2.legend(loc="best", fontsize=8)
    return fig


def gramian_figure(loop: InputTrace, sliding: SlidingGramian, alpha: float) -> Any:
    """u(t) along the closed loop (7) and λ_min of the sliding-window Gramian W(t − T/2, t + T/2).

    Parameters
    ----------
    loop : InputTrace
        The input along the closed loop (``t``, ``u`` and ``zero_crossings()``), e.g. the
        ``ClosedLoopInput`` of the loop simulation.
    sliding : SlidingGramian
        λ_min of the Gramian on sliding windows along the same input.
    alpha : float
        The observer's α of the loop (shown in the title).

    Returns
    -------
    matplotlib.figure.Figure
        Two panels: u(t) and λ_min W, with the zero crossings of u marked.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 5.5), layout="constrained")
    ax_u, ax_l = fig.subplots(2, 1, sharex=True)
    ax_u.plot(loop.t, loop.u, color="C0", lw=1.5)
    ax_u.axhline(0.0, color="0.5", lw=0.8)
    ax_u.set_ylabel("u(t)")
    ax_u.set_title(f"closed loop (7), α = {alpha:g}: input and observability along the trajectory")
    ax_l.semilogy(sliding.t_center, np.maximum(sliding.lambda_min, 1e-300), color="C3", lw=1.5)
    ax_l.set_ylabel(f"λ_min W, window T = {sliding.window:g}")
    ax_l.set_xlabel("t (window centre)")
    for tc in loop.zero_crossings():
        for ax in (ax_u, ax_l):
            ax.axvline(tc, color="C1", ls="--", lw=0.8)
    return fig
