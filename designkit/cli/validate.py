"""``designkit validate``: Monte Carlo check of the certified α₀ on samples of B."""

from __future__ import annotations

import typer
from rich.progress import Progress
from rich.table import Table

from designkit.cli.common import PROBLEM_HELP, console, print_json, resolve_inputs, user_errors


def validate_cmd(
    alpha: float = typer.Option(None, "--alpha", help="α to validate (default: the certified α₀)."),
    psi: float = typer.Option(..., "--psi", help="ψ ≥ ‖ẑ(0) − z(0)‖ on B."),
    level: float = typer.Option(..., "--level", help="c: D_k ⊇ disc x̄² + ȳ² ≤ c (as certify semiglobal)."),
    samples: int = typer.Option(1000, "--samples", help="Number of seeded uniform samples of B."),
    seed: int = typer.Option(0, "--seed", help="Sampling seed."),
    find_threshold: bool = typer.Option(False, "--find-threshold",
                                        help="Bisect α for the empirical threshold."),
    threshold_samples: int = typer.Option(200, "--threshold-samples",
                                          help="Samples used by the bisection (the first ones)."),
    outer_level: float = typer.Option(None, "--outer-level", help="c_out of D_{k+1} (W units)."),
    t_final: float = typer.Option(None, "--t-final", help="Horizon (default 200 r)."),
    target_tol: float = typer.Option(None, "--target-tol", help="Neighbourhood radius (default 0.25 r)."),
    law: str = typer.Option(None, "--law", help="recommended (default), paper, baseline, kind or .json."),
    engine: str = typer.Option("auto", "--engine", help="Simulator engine: auto (compiled) or numpy."),
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Simulate (7) from samples of B and check what Section 3.3 claims at α."""
    # lazy (both): the validation and the certificates import numba and cvxpy
    from designkit.analysis.validate import validate
    from designkit.certificates.semiglobal import semiglobal_certificate

    with user_errors():
        if engine not in ("auto", "compiled", "numpy"):
            raise ValueError(f"--engine must be auto, compiled or numpy; got {engine!r}")
        if samples < 1:
            raise ValueError(f"--samples must be a positive integer; got {samples}")
        if alpha is not None and not alpha > 0:
            raise ValueError(f"--alpha must be positive; got {alpha}")
        prob, lw, _ = resolve_inputs(problem, law)
        with Progress(console=console, transient=True, disable=json_out) as prog:
            task = prog.add_task("certifying α₀", total=1.0)
            sg = semiglobal_certificate(prob, lw, psi=psi, level=level, outer_level=outer_level)
            if sg.status != "ok":
                raise ValueError(f"no certificate for this B: {sg.message}")

            def progress(msg: str, frac: float) -> None:
                prog.update(task, description=msg, completed=min(frac, 1.0))

            a = sg.alpha_0 if alpha is None else alpha
            out = validate(prob, lw, alpha=a, psi=psi, cert=sg.lyapunov, samples=samples, seed=seed,
                           t_final=t_final, target_tol=target_tol, find_threshold_flag=find_threshold,
                           threshold_samples=threshold_samples, progress=progress, engine=engine)
    out["alpha_0"] = sg.alpha_0
    if find_threshold and out.get("alpha_empirical"):
        out["ratio_alpha0_over_empirical"] = sg.alpha_0 / out["alpha_empirical"]
    if json_out:
        print_json(out)
        return
    t = Table(title=f"validation at α = {out['alpha']:.4g} (α₀ = {sg.alpha_0:.4g}), {lw.name}")
    t.add_column("check")
    t.add_column("passed")
    for k in ("stayed_bounded", "eps_nonincreasing", "converged"):
        t.add_row(k, f"{out[k]} / {out['samples']}")
    console.print(t)
    console.print(f"criteria: {out['criteria']}")
    if find_threshold:
        console.print(f"empirical threshold α ≈ {out.get('alpha_empirical')} on "
                      f"{out.get('threshold_samples')} samples; α₀/α_emp = "
                      f"{out.get('ratio_alpha0_over_empirical')}")
    for f in out["failures"]:
        console.print(f"failure: {f}")


def register(app: typer.Typer) -> None:
    """Add this command to the ``designkit`` application.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("validate")(validate_cmd)
