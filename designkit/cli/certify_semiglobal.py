"""``designkit certify semiglobal``: the certified α₀ of Theorem 2 for a bounded set B."""

from __future__ import annotations

from contextlib import nullcontext

import typer
from rich.table import Table

from designkit.cli.common import PROBLEM_HELP, console, print_json, resolve_inputs, user_errors


def semiglobal(
    psi: float = typer.Option(..., "--psi", help="ψ ≥ ‖ẑ(0) − z(0)‖ on B."),
    level: float = typer.Option(..., "--level", help="c: D_k contains the disc x̄² + ȳ² ≤ c "
                                "(D_k = {W ≤ c(1 + μh⁺)} for the constructed W)."),
    outer_level: float = typer.Option(None, "--outer-level", help="Level c_out of D_{k+1} in W "
                                      "units (default: ratio c_out/c_in optimized for α₀)."),
    outer_ratio: float = typer.Option(None, "--outer-ratio", help="Fixed ratio c_out/c_in."),
    law: str = typer.Option(None, "--law", help="recommended (default), paper, baseline, a kind or "
                            "a law .json file."),
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    quick: bool = typer.Option(False, "--quick", help="Coarser cells (faster, larger α₀)."),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Certify α₀: for α > α₀ every solution of (7) from B stays bounded (Section 3.3)."""
    # lazy: the certificates import cvxpy and casadi, off `designkit --help`
    from designkit.certificates.semiglobal import semiglobal_certificate

    with user_errors():
        prob, lw, src = resolve_inputs(problem, law)
        with console.status("certifying the strict Lyapunov function by interval cells",
                            spinner="dots") if not json_out else nullcontext():
            sg = semiglobal_certificate(prob, lw, psi=psi, level=level, outer_level=outer_level,
                                        outer_ratio=outer_ratio, quick=quick)
            v = sg.verify()
    d = sg.to_dict(v)
    out = {"alpha_0": sg.alpha_0, "R": sg.R, "tau": sg.tau, "m": sg.m, "G": sg.G,
           "levels": list(sg.levels), "psi": sg.psi, "verified": v.verified, "level": level,
           "dist": sg.dist, "status": sg.status, "message": sg.message, "law": lw.name,
           "law_source": src, "V": d["V"], "guarantee": sg.guarantee,
           "ingredients": sg.ingredients, "verification": v.to_dict()}
    if json_out:
        print_json(out)
    else:
        t = Table(title=f"Theorem 2, Section 3.3 — {lw.name}")
        t.add_column("quantity")
        t.add_column("value")
        t.add_column("method")
        for k in ("m", "G", "R", "dist", "tau", "alpha_0"):
            ing = sg.ingredients.get(k, {})
            t.add_row(k, f"{getattr(sg, k):.6g}", str(ing.get("method", "")))
        console.print(t)
        console.print(f"V = {d['V']}\nlevels (c_in, c_out) = {sg.levels}")
        console.print(f"verified: {'[green]yes' if v.verified else '[red]no'}[/] — {v.message}")
        console.print(sg.guarantee if sg.status == "ok" else f"[red]{sg.status}[/]: {sg.message}")
    if sg.status != "ok" or not v.verified:
        raise typer.Exit(code=1)



def register(certify_app: typer.Typer) -> None:
    """Add the ``semiglobal`` subcommand to the ``certify`` sub-app.

    Parameters
    ----------
    certify_app : typer.Typer
        The ``certify`` sub-application.
    """
    certify_app.command("semiglobal")(semiglobal)
