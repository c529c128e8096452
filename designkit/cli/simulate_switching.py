"""``designkit simulate --observer switching``: Brivadis & Sacchelli's switching design, one run."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rich.table import Table

from designkit.cli.common import console, print_json
from designkit.simulation.switching import SwitchingDesign, is_norm_output_problem, simulate_switching

__all__ = ["parse_gain", "run_switching"]


def parse_gain(text: str | None) -> list[float] | None:
    """``--k "0,2"`` (or ``"0 2"``) as two finite numbers; None stays None.

    Parameters
    ----------
    text : str or None
        The option's value.

    Returns
    -------
    list of float or None

    Raises
    ------
    ValueError
        If the text is not two finite numbers.
    """
    if text is None:
        return None
    try:
        vals = [float(v) for v in str(text).replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"--k must be two numbers K₁,K₂ (e.g. 0,2); got {str(text)[:40]!r}") from None
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"--k must be two finite numbers K₁,K₂ (e.g. 0,2); got {str(text)[:40]!r}")
    return vals


def run_switching(prob: Any, *, alpha: float | None, period: float | None, k: list[float] | None,
                  z0: np.ndarray | None, zhat0: np.ndarray | None, t_final: float, method: str,
                  json_out: bool) -> None:
    """Run the switching design on ``prob`` from one initial state and print the result.

    Parameters
    ----------
    prob : Problem
        A norm-output problem (the ``oscillator``).
    alpha : float or None
        α of the observer gain L(u) = (0, u, α) (default 1).
    period : float or None
        The phase duration T (default √2/‖B‖).
    k : list of float or None
        The stabilizing gain K of u₂ = −K x̂ (default 2B').
    z0 : (1, 3) ndarray or None
        z(0) = (x₁, x₂, y) on the manifold y = ‖x‖²/2 (default the authors' (1, 0, 1/2)).
    zhat0 : (1, 3) ndarray or None
        ẑ(0); its output entry is reset to the measured y(0) (default (√2/2, √2/2, ·)).
    t_final : float
        Horizon: ⌈t_final / 2T⌉ whole cycles are run.
    method : str
        ``"auto"`` (DOP853), ``"dop853"`` or ``"dopri5"``.
    json_out : bool
        Print JSON instead of a table.

    Raises
    ------
    ValueError
        If the problem is not a norm-output problem, or a parameter or state is out of range.
    """
    if not is_norm_output_problem(prob):
        raise ValueError(f"--observer switching needs a planar plant with the norm output y = ‖x‖²/2 "
                         f"embedded as z = (x₁, x₂, y) (the 'oscillator'); {prob.name!r} is not one")
    design = SwitchingDesign.authors(prob, T=period, K=k, alpha=1.0 if alpha is None else alpha)
    i, j = prob.feedback_indices
    a = math.sqrt(2.0) / 2.0
    x0 = np.array([[1.0, 0.0]]) if z0 is None else z0[:, [i, j]]
    xh0 = np.array([[a, a]]) if zhat0 is None else zhat0[:, [i, j]]
    if z0 is not None:
        y = 0.5 * float(x0[0] @ x0[0])
        if not math.isclose(float(z0[0, 3 - i - j]), y, rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(f"--z0 is off the manifold y = ‖x‖²/2: y = {float(z0[0, 3 - i - j])!r}, "
                             f"‖x‖²/2 = {y!r}")
    n_cycles = max(1, math.ceil(t_final / (2.0 * design.T) - 1e-12))
    with console.status("simulating the switching loop (the first run compiles the kernel)", spinner="dots"):
        r = simulate_switching(design, x0, xh0, n_cycles, samples_per_phase=8,
                               method="dop853" if method == "auto" else method)
    e = r.eps_norm[0]
    sg = np.sign(r.u[0][np.isfinite(r.u[0])])
    sg = sg[sg != 0]
    out = {
        "status": str(r.status[0]),
        "t_final": float(r.t[-1]),
        "final_z": r.z[0, -1].tolist(),
        "final_zhat": r.zhat[0, -1].tolist(),
        "max_eps": float(np.nanmax(e)),
        "time_to_target": None,  # the switching loop has no target event (it converges slowly)
        "n_sign_changes": int(np.sum(sg[1:] != sg[:-1])),  # of u at the samples
        "method": "dop853" if method == "auto" else method,
        "n_accepted": int(r.n_accepted[0]),
        "alpha": design.alpha,
        "law": "switched: u1 = (‖x‖ + ‖xhat‖)/sqrt(2) in observation, u2 = -K xhat in stabilization",
        "problem": prob.name,
        "observer": design.to_dict(),
        "phases": [{"t": float(t0), "kind": kd} for t0, kd in r.phases],
        "n_cycles": n_cycles,
        "V_final": float(r.V[0, -1]),
        "max_abs_u": r.max_abs_u,
    }
    if json_out:
        print_json(out)
        return
    fmt = lambda v: "[" + ", ".join(f"{x:.6g}" for x in v) + "]"  # noqa: E731
    t = Table(title=f"switching design on {prob.name}: T = {design.T:.6g}, K = {fmt(design.K)}, "
                    f"L(u) = K0 + u K1, α = {design.alpha:g}")
    t.add_column("quantity")
    t.add_column("value")
    t.add_row("status", out["status"])
    t.add_row("cycles (t_final)", f"{n_cycles} ({out['t_final']:.6g})")
    t.add_row("final z", fmt(out["final_z"]))
    t.add_row("final ẑ", fmt(out["final_zhat"]))
    t.add_row("‖x‖² + ‖x̂‖²: start → end", f"{float(r.V[0, 0]):.6g} → {out['V_final']:.6g}")
    t.add_row("‖ε‖: start → end (never increases)", f"{float(e[0]):.6g} → {float(e[-1]):.6g}")
    t.add_row("max ‖u‖ (saturation at ±u_max)", f"{out['max_abs_u']:.6g} (u_max = {prob.u_max:g})")
    first = ", ".join(f"{kd} at {t0:.4g}" for t0, kd in r.phases[:3])
    t.add_row("phases", f"{len(r.phases)}, first: {first}")
    console.print(t)
