"""``designkit simulate``: one trajectory of the output-feedback loop (7)."""

from __future__ import annotations

import math
from typing import Any

import typer
from rich.table import Table

from designkit.cli.common import (
    ALPHA_MAX,
    PROBLEM_HELP,
    check_number,
    check_output_path,
    check_seed,
    console,
    err_console,
    exclusive,
    print_json,
    resolve_inputs,
    user_errors,
)

LAW_HELP = ("recommended (default), paper/maillot, baseline/smooth_step, a registered law kind or the "
            "path of a law .json file.")


def simulate_cmd(
    alpha: float = typer.Option(..., "--alpha", help="Observer parameter α > 0 (K' = (α, 2, 0))."),
    x0: tuple[float, float, float] = typer.Option(
        None, "--x0", help="Initial (x, y, θ) of the drone (default: Figure 2's 3 5 π/4)."
    ),
    z0: tuple[float, float, float] = typer.Option(
        None, "--z0", help="Initial z = (z₁, z₂, z₃) on 𝒵 instead of --x0."
    ),
    zhat0: tuple[float, float, float] = typer.Option(
        (-7.0, 5.0, 4.0), "--zhat0", help="Initial observer state ẑ(0) (default: Figure 2's -7 5 4)."
    ),
    t_final: float = typer.Option(60.0, "--t-final", help="Horizon T."),
    law: str = typer.Option(None, "--law", help=LAW_HELP),
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    target_tol: float = typer.Option(0.05, "--target-tol", help="Radius of the target neighbourhood."),
    eps_tol: float = typer.Option(0.05, "--eps-tol", help="Bound on ‖ε‖ in the target neighbourhood."),
    noise_sigma: float = typer.Option(0.0, "--noise-sigma", help="σ of the measurement noise on ρ²."),
    bias: float = typer.Option(0.0, "--bias", help="Constant bias on the measured ρ²."),
    seed: int = typer.Option(0, "--seed", help="Noise seed."),
    plot: str = typer.Option(None, "--plot", help="Write the figure (both frames) to a PNG/SVG/PDF file."),
    method: str = typer.Option(
        "auto", "--method", help="Runge–Kutta pair: auto (DOP853 unless stiff), dop853 or dopri5."
    ),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Simulate (7): drone (5), observer (6) with K' = (α, 2, 0), feedback u(ẑ₂, ẑ₃).

    JSON keys: status, t_final, final_z, final_zhat, max_eps (max ‖ε‖), time_to_target (null if not
    reached), n_sign_changes (of u), method, n_accepted (steps), alpha, law, problem, plot (only
    with --plot).
    """
    # lazy (both): the simulator and Figure 2 import numba and matplotlib, off `designkit --help`
    from designkit.report.sections.simulations import draw_figure2
    from designkit.simulation import simulate

    with user_errors():
        check_output_path("--plot", plot, (".png", ".svg", ".pdf"))
        check_number("--alpha", alpha, positive=True, maximum=ALPHA_MAX)
        check_number("--t-final", t_final, positive=True)
        check_number("--target-tol", target_tol, positive=True)
        check_number("--eps-tol", eps_tol, positive=True)
        check_number("--noise-sigma", noise_sigma, nonneg=True)
        check_number("--bias", bias)
        check_seed("--seed", seed)
        for name, vec in (("--x0", x0), ("--z0", z0), ("--zhat0", zhat0)):
            for v in vec or ():
                check_number(name, v)
        if method not in ("auto", "dop853", "dopri5"):
            raise ValueError(f"--method must be auto, dop853 or dopri5; got {method[:40]!r}")
        exclusive(**{"--x0": x0, "--z0": z0})
        if x0 is None:
            x0 = (3.0, 5.0, math.pi / 4)  # Figure 2's
        prob, lw, _ = resolve_inputs(problem, law)
        zh = [float(v) for v in zhat0]
        kw: dict[str, Any] = dict(
            zhat0=zh,
            t_final=t_final,
            target_tol=target_tol,
            eps_tol=eps_tol,
            noise_sigma=noise_sigma,
            bias=bias,
            seed=seed,
            method=method,
        )
        msg = "simulating (the first run compiles the kernel; it is cached)"
        with console.status(msg, spinner="dots"):
            if z0 is not None:
                tr = simulate(prob, lw, alpha, z0=[float(v) for v in z0], **kw)
            else:
                tr = simulate(prob, lw, alpha, x0=x0, **kw)
    out = tr.to_dict()
    out["law"] = lw.name
    out["problem"] = prob.name
    if plot is not None:
        fig = draw_figure2([tr], prob, (alpha,))
        fig.savefig(plot, dpi=120)
        out["plot"] = str(plot)
    if json_out:
        print_json(out)
        return
    t = Table(title=f"(7) with α = {alpha:g}, {lw.name}, {prob.name}")
    t.add_column("quantity")
    t.add_column("value")
    fmt = lambda v: "[" + ", ".join(f"{x:.6g}" for x in v) + "]"  # noqa: E731
    t.add_row("status", out["status"])
    t.add_row("t_final", f"{out['t_final']:g}")
    t.add_row("final z", fmt(out["final_z"]))
    t.add_row("final ẑ", fmt(out["final_zhat"]))
    t.add_row("max ‖ε‖", f"{out['max_eps']:.6g}")
    ttt = out["time_to_target"]
    t.add_row("time to target", "not reached" if ttt is None else f"{ttt:.6g}")
    t.add_row("sign changes of u", str(out["n_sign_changes"]))
    t.add_row("accepted steps", f"{out['n_accepted']} ({tr.method})")
    if tr.x is not None:
        t.add_row("final (x, y, θ)", fmt([tr.x[-1], tr.y[-1], tr.theta[-1]]))
    console.print(t)
    if plot is not None:
        err_console.print(f"figure written to {plot}")


def register(app: typer.Typer) -> None:
    """Add this command to the ``designkit`` application.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("simulate")(simulate_cmd)
