"""``designkit synthesize``: optimize a bounded law with IPOPT, certify it, evaluate it.

The drone (and any problem with its half-plane structure) gets the structured C² family and its
GAS certificate; any other problem with a closed planar feedback subsystem gets the smooth
bounded family from its LQR start and the region certificate of
:func:`designkit.certificates.region.certify_law_region`."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

import designkit.limits as _limits
from designkit.cli.common import (
    PROBLEM_HELP,
    check_number,
    check_output_path,
    console,
    err_console,
    print_json,
    resolve_inputs,
    user_errors,
)


def synthesize_cmd(
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    u_max: float = typer.Option(None, "--u-max", help="Input bound of the built-in drone (default 1)."),
    out_file: str = typer.Option("", "--out", help="Write the synthesized law as JSON to this file."),
    n_train: int = typer.Option(24, "--n-train", help="Training initial states."),
    max_iter: int = typer.Option(60, "--max-iter", help="IPOPT iteration limit."),
    horizon: float = typer.Option(None, "--horizon",
                                  help="Training horizon: units of r for the drone's structured family "
                                       "(default 30), units of the LQR start's time constant otherwise "
                                       "(default 8)."),
    n_eval: int = typer.Option(200, "--n-eval", help="Evaluation states (0 skips the evaluation)."),
    eval_horizon: float = typer.Option(3000.0, "--eval-horizon", help="Evaluation horizon."),
    engine: str = typer.Option("auto", "--engine",
                               help="Evaluation integrator: auto (compiled simulator), numpy, scipy."),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Synthesize a bounded stabilizing law for (9) (CasADi + IPOPT), certify it, evaluate it on the
    evaluation set against the baseline; exit 1 if the synthesis failed or nothing is certified.

    The drone's structure (u* = u_max and the half-plane Lyapunov identity) gets the structured
    C² family, its GAS certificate and the smooth-step baseline.  Any other problem with a closed
    planar feedback subsystem gets the smooth bounded family (u_min ≤ u ≤ u_max by construction,
    λ(z*) = u*) trained from its LQR start, the region certificate (local exponential stability
    from the exact Jacobian, a sublevel set {δz'Pδz ≤ c} proved by interval cells) stored on the
    law, and the LQR start as the baseline (evaluation states uniform in the training square).

    JSON keys: status, message, theta, theta_start, cost_start, cost, iterations, solve_time_s,
    training, law, evaluation (null with --n-eval 0), out, certified (the GAS or region
    certificate), path (only when the problem has no half-plane structure: "general"), start
    (only when general: the LQR start and why), local (only when general: the exact Jacobian test),
    region (only when general: the certified region as data).
    """
    # lazy: casadi (IPOPT), the certificates and the simulator (numba) stay off `designkit --help`
    from designkit.cli.synthesize_run import run_synthesis, save_law

    out = Path(out_file) if out_file else None
    with user_errors():
        check_output_path("--out", out_file or None, (".json",))
        check_number("--n-train", n_train, minimum=1, maximum=10_000)
        check_number("--max-iter", max_iter, minimum=0, maximum=100_000)
        if horizon is not None:
            check_number("--horizon", horizon, positive=True)
        check_number("--n-eval", n_eval, minimum=0, maximum=_limits.LIMITS.max_samples)
        check_number("--eval-horizon", eval_horizon, positive=True)
        if engine not in ("auto", "numpy", "scipy"):
            raise ValueError(f"--engine must be auto, numpy or scipy; got {engine[:40]!r}")
        prob, _, _ = resolve_inputs(problem, u_max=u_max, with_law=False)
        with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"),
                      TimeElapsedColumn(), console=err_console, transient=True, disable=json_out) as prog:
            task = prog.add_task("IPOPT", total=max_iter, info="")

            def on_iter(k: int, J: float) -> None:
                prog.update(task, completed=min(k, max_iter), info=f"iter {k}  J = {J:.6g}")

            def on_stage(text: str) -> None:
                prog.update(task, description=text, info="")

            res, region, evals = run_synthesis(prob, n_train=n_train, max_iter=max_iter, horizon=horizon,
                                               n_eval=n_eval, eval_horizon=eval_horizon, engine=engine,
                                               on_iteration=on_iter, on_stage=on_stage)
        if out is not None:
            save_law(res.law, out)
    data = res.to_dict() | {"evaluation": evals, "out": None if out is None else str(out),
                            "certified": bool((res.law.certificate or {}).get("ok"))}
    if region is not None:
        data["region"] = region.certified_region()
    if json_out:
        print_json(data)
    else:
        console.print(f"[bold]synthesis[/]: {res.status} ({res.message}), {res.iterations} iterations, "
                      f"{res.solve_time_s:.1f} s; J: {res.cost_start:.6g} → {res.cost:.6g}")
        mark = "[green]checked[/]" if data["certified"] else "[red]NOT checked[/]"
        what = "region certificate" if region is not None else "GAS certificate"
        console.print(f"{what}: {mark} — {(res.law.certificate or {}).get('message', '')}")
        if res.start is not None:
            console.print(f"start: {res.start.get('message', '')}")
        if evals:
            square = ("the training square" if region is not None else "[−10r, 10r]²")
            t = Table(title=f"evaluation: {n_eval} states in {square}, horizon {eval_horizon:g}, "
                            "tol 0.05 r")
            for col in ("law", "reached", "median time", "max time", "engine"):
                t.add_column(col)
            for e in evals:
                t.add_row(e["law"], f"{e['fraction_reached']:.3f}",
                          "inf" if e["median_time"] is None else f"{e['median_time']:.3f}",
                          "inf" if e["max_time"] is None else f"{e['max_time']:.3f}", e["engine"])
            console.print(t)
        if out is not None:
            console.print(f"law written to {out}")
    if not res.ok or (region is not None and not data["certified"]):
        raise typer.Exit(code=1)


def register(app: typer.Typer) -> None:
    """Add this command to the ``designkit`` application.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("synthesize")(synthesize_cmd)
