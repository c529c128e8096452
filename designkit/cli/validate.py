"""``designkit validate``: Monte Carlo check of the certified α₀ on samples of B."""

from __future__ import annotations

import typer
from rich.progress import Progress
from rich.table import Table

import designkit.limits as _limits
from designkit.cli.common import (
    ALPHA_MAX,
    PROBLEM_HELP,
    check_number,
    check_seed,
    console,
    print_json,
    resolve_inputs,
    user_errors,
)


def validate_cmd(
    alpha: float = typer.Option(None, "--alpha", help="α to validate (default: the certified α₀)."),
    psi: float = typer.Option(..., "--psi", help="ψ ≥ ‖ẑ(0) − z(0)‖ on B."),
    level: float = typer.Option(..., "--level", help="c: D_k ⊇ disc x̄² + ȳ² ≤ c (as certify semiglobal)."),
    samples: int = typer.Option(1000, "--samples", help="Number of seeded uniform samples of B."),
    seed: int = typer.Option(0, "--seed", help="Sampling seed."),
    find_threshold: bool = typer.Option(False, "--find-threshold",
                                        help="Search the empirical thresholds α_bounded and "
                                        "α_converged adversarially."),
    threshold_samples: int = typer.Option(256, "--threshold-samples",
                                          help="Random states per α before the evolution strategy."),
    outer_level: float = typer.Option(None, "--outer-level", help="c_out of D_{k+1} (W units of "
                                      "the paper's chain; then its W is used)."),
    t_final: float = typer.Option(None, "--t-final", help="Horizon (default T_c(α) from the decay "
                                  "rate λ(α))."),
    target_tol: float = typer.Option(None, "--target-tol", help="Neighbourhood radius (default 0.25 r)."),
    law: str = typer.Option(None, "--law", help="recommended (default), paper, baseline, kind or .json."),
    engine: str = typer.Option("auto", "--engine", help="Simulator engine: auto (compiled) or numpy."),
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Simulate (7) from samples of B and check what Section 3.3 claims at α.

    The certificate is the dissipation bound (``certify semiglobal``'s ``alpha_0``).  JSON keys
    ``alpha_bounded`` and ``alpha_converged`` are the empirical thresholds of the two properties
    (adversarial search; null without ``--find-threshold``); ``alpha_empirical`` is an alias of
    ``alpha_bounded`` (the property α₀ certifies).

    JSON keys: alpha, alpha_0, samples, seed, psi, levels, t_final, t_final_rule, target_tol,
    eps_tol, stayed_bounded, eps_nonincreasing, converged (counts), all_ok, max_V_over_c_out,
    median_time_to_target, failures, n_failures, engine, criteria, duration_s, bounded_for_all_t,
    alpha_bounded, alpha_converged, alpha_empirical, thresholds_searched (and with
    --find-threshold: thresholds, ratio_alpha0_over_bounded, ratio_alpha0_over_empirical).
    """
    # lazy (both): the validation and the certificates import numba and cvxpy
    from designkit.analysis import adversarial, validate
    from designkit.certificates import dissipation, semiglobal

    with user_errors():
        if engine not in ("auto", "compiled", "numpy"):
            raise ValueError(f"--engine must be auto, compiled or numpy; got {engine!r}")
        check_number("--samples", samples, minimum=1, maximum=_limits.LIMITS.max_samples)
        check_number("--threshold-samples", threshold_samples, minimum=1, maximum=_limits.LIMITS.max_samples)
        check_seed("--seed", seed)
        check_number("--alpha", alpha, positive=True, maximum=ALPHA_MAX)
        check_number("--psi", psi, positive=True)
        check_number("--level", level, positive=True)
        check_number("--outer-level", outer_level, positive=True)
        check_number("--t-final", t_final, positive=True)
        check_number("--target-tol", target_tol, positive=True)
        if outer_level is not None and not outer_level > level:
            raise ValueError(f"--outer-level must be > --level; got {outer_level} and {level}")
        prob, lw, _ = resolve_inputs(problem, law)
        with Progress(console=console, transient=True, disable=json_out) as prog:
            task = prog.add_task("certifying α₀", total=1.0)
            if outer_level is not None:
                sg = semiglobal.semiglobal_certificate(prob, lw, psi=psi, level=level,
                                                       outer_level=outer_level)
                dc = dissipation.dissipation_certificate(prob, lw, psi=psi, level=level,
                                                         lyapunov=sg.lyapunov)
            else:
                dc = dissipation.dissipation_certificate(prob, lw, psi=psi, level=level)
            if dc.status != "ok":
                raise ValueError(f"no certificate for this B: {dc.message}")

            def progress(msg: str, frac: float) -> None:
                prog.update(task, description=msg, completed=min(frac, 1.0))

            # α₀ = 0 certifies every α > 0: validate at α = 1 then
            a = (dc.alpha_0 if dc.alpha_0 > 0 else 1.0) if alpha is None else alpha
            out = validate.validate(prob, lw, alpha=a, psi=psi, cert=dc.lyapunov, samples=samples, seed=seed,
                           t_final=t_final, target_tol=target_tol, progress=progress, engine=engine)
            z0, zh0 = validate.sample_B(prob, dc.lyapunov, psi, samples, seed)
            bc = adversarial.bounded_check(prob, lw, dc, a, z0, zh0, engine=engine)
            out["bounded_for_all_t"] = {
                "bounded": int((bc["code"] == 1).sum()), "left_D_k+1": int((bc["code"] == 0).sum()),
                "undecided": int((bc["code"] == -1).sum()), "t_max": bc["t_max"],
                "rule": "peak of W ≤ c_out on [0, T], then the dissipation tail ‖ε(T)‖² < "
                        "2αΦ_rem(W(T)) (no exit possible after T)"}
            th = None
            if find_threshold:
                th = adversarial.thresholds(prob, lw, dc, alpha_hi=max(dc.alpha_0, 1.0), engine=engine,
                                search={"samples": threshold_samples, "seed": seed},
                                progress=progress)
    out["alpha_0"] = dc.alpha_0
    out["alpha_bounded"] = None if th is None else th["alpha_bounded"]
    out["alpha_converged"] = None if th is None else th["alpha_converged"]
    out["alpha_empirical"] = out["alpha_bounded"]  # alias: the property α₀ certifies
    out["thresholds_searched"] = th is not None
    if th is not None:
        out["thresholds"] = {p: {k: th[p][k] for k in ("alpha", "alpha_failing", "message", "search",
                                                      "samples", "horizon_rule", "tried", "horizons")
                                 if k in th[p]} for p in ("bounded", "converged")}
        ab = th["alpha_bounded"]
        out["ratio_alpha0_over_bounded"] = dc.alpha_0 / ab if ab else None
        out["ratio_alpha0_over_empirical"] = out["ratio_alpha0_over_bounded"]
    if json_out:
        print_json(out)
        return
    t = Table(title=f"validation at α = {out['alpha']:.4g} (α₀ = {dc.alpha_0:.4g}), {lw.name}")
    t.add_column("check")
    t.add_column("passed")
    for k in ("stayed_bounded", "eps_nonincreasing", "converged"):
        t.add_row(k, f"{out[k]} / {out['samples']}")
    bt = out["bounded_for_all_t"]
    t.add_row("bounded for all t (dissipation tail)", f"{bt['bounded']} / {out['samples']} "
              f"({bt['undecided']} undecided)")
    console.print(t)
    console.print(f"criteria: {out['criteria']}")
    if th is not None:
        for p in ("bounded", "converged"):
            console.print(f"α_{p} = {th['alpha_' + p]}: {th[p]['message']} ({th[p]['search']}; "
                          f"horizon {th[p]['horizon_rule']})")
        console.print(f"α₀/α_bounded = {out['ratio_alpha0_over_bounded']}")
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
