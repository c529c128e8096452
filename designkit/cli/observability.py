"""``designkit observability``: frozen ranks, the singular input set and the nonlinear rank."""

from __future__ import annotations

from typing import Any

import typer
from rich.table import Table

from designkit.cli.common import (
    ALPHA_MAX,
    PROBLEM_HELP,
    check_number,
    console,
    print_json,
    resolve_inputs,
    user_errors,
)


def _show(data: dict[str, Any]) -> None:
    t = Table(title=f"Frozen pair (C, A + uB) of {data['problem']}: observability matrix obsv(A + uB, C)")
    t.add_column("u", justify="right")
    t.add_column("rank", justify="right")
    t.add_column("σ_min", justify="right")
    t.add_column("observable")
    for key, rank in data["rank_at"].items():
        ok = rank == data["n"]
        t.add_row(key, f"{rank}/{data['n']}", f"{data['sigma_min_at'][key]:.3g}",
                  "[green]yes[/]" if ok else "[bold red]no[/]")
    console.print(t)
    if data["never_observable"]:
        console.print(f"[bold red]never observable[/]: generic rank {data['generic_rank']} < "
                      f"{data['n']} for every u")
    else:
        exact = ", ".join(data["singular_inputs_exact"]) or "∅"
        console.print(f"[bold]singular input set[/] (gcd of maximal minors "
                      f"{data['gcd_of_maximal_minors']}): {{{exact}}}")
    for key, label in (("nonlinear", "reduced model"), ("nonlinear_original", "original model")):
        nl = data.get(key)
        if nl is None:
            continue
        console.print(f"[bold]nonlinear rank condition[/], {label} (states {', '.join(nl['states'])},"
                      f" Lie derivatives up to order {nl['max_order']}): {nl['summary']}")
    e = Table(title="Error pair (C, A + uB − KC), K = (αI + A')C' (Section 3.1)")
    for col in ("u", "α", "rank", "σ_min", "max Re λ"):
        e.add_column(col, justify="right")
    for row in data["error_pair"]:
        e.add_row(f"{row['u']:g}", f"{row['alpha']:g}", str(row["rank"]), f"{row['sigma_min']:.3g}",
                  f"{row['max_real_eigenvalue']:.3g}")
    console.print(e)
    bad = data.get("error_pair_unstable_at") or []
    if bad:
        worst = max(row["max_real_eigenvalue"] for row in data["error_pair"])
        console.print(
            f"[bold red]warning[/]: the error pair A + uB − KC with K = (αI + A')C' is unstable at "
            f"u = {', '.join(f'{u:g}' for u in bad)} (max Re λ = {worst:+.3g} > 0): the paper's "
            f"observer gain does not converge for {data['problem']}; "
            f"`designkit certify observer --problem …` searches a gain by LMI"
        )


def observability(
    problem: str = typer.Option("drone", "--problem", "-p", help=PROBLEM_HELP),
    u_max: float = typer.Option(None, "--u-max",
                                help="Input bound u_max of the built-in drone (default 1)."),
    alpha: float = typer.Option(3.0, "--alpha", help="Observer parameter α of K = (αI + A')C'."),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Observability of a problem: rank and σ_min of obsv(A + uB, C) at u_min, 0, u_max, the
    exact singular input set, the nonlinear rank condition and the error pair of Section 3.1.

    JSON keys: problem (its name), n, rank_at (input → rank; keys are the input values as
    strings), singular_inputs (floats), never_observable, nonlinear (object, or null without a
    symbolic model), and sigma_min_at, singular_inputs_exact, singular_inputs_in_bounds,
    generic_rank, gcd_of_maximal_minors, nonlinear_original, error_pair.
    """
    # lazy: designkit.observability imports python-control and matplotlib, off `designkit --help`
    from designkit.observability.diagnostics import summary

    with user_errors():
        check_number("--alpha", alpha, positive=True, maximum=ALPHA_MAX)
        prob, _, _ = resolve_inputs(problem, u_max=u_max, with_law=False)
        data = summary(prob, alpha=alpha)
    if json_out:
        print_json(data)
    else:
        _show(data)


def register(app: typer.Typer) -> None:
    """Add this command to the ``designkit`` application.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("observability")(observability)
