"""``designkit prove``: run every claim check of ``proofs/`` and print a table."""

from __future__ import annotations

import typer
from rich.progress import Progress
from rich.table import Table

from designkit.cli.common import console, err_console, print_json

STATUS_STYLE = {"PASS": "green", "FAIL": "bold red", "NOT VERIFIED": "yellow"}


def prove(
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
    only: str = typer.Option("", "--only", help="Run only claims whose id contains this text."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Show each claim's statement and method."),
) -> None:
    """Run one check per claim of the paper (proofs/); exit 1 on any FAIL or NOT VERIFIED.

    JSON keys: claims (one object per claim: id, statement, method, status, margin, evidence),
    all_passed.
    """
    import proofs

    mods = [m for m in proofs.claim_modules() if only in m.CLAIM_ID]
    if not mods:
        err_console.print(f"[bold red]error:[/] no claim id contains {only!r}")
        raise typer.Exit(code=2)
    results = []
    with Progress(console=console, transient=True, disable=json_out) as progress:
        task = progress.add_task("checking claims", total=len(mods))
        for mod in mods:
            progress.update(task, description=f"checking {mod.CLAIM_ID}")
            results.append(mod.check())
            progress.advance(task)
    if json_out:
        print_json({"claims": [r.to_dict() for r in results],
                    "all_passed": all(r.passed for r in results)})
    else:
        table = Table(title="Claims of the paper")
        cols = ["id", "section", "status", "margin", "time"] + (["statement", "method"] if verbose else [])
        for col in cols:
            table.add_column(col, no_wrap=col == "id")
        for r in results:
            m = r.to_dict()["margin"]
            row = [r.id, r.section, f"[{STATUS_STYLE[r.status]}]{r.status}[/]",
                   "" if m is None else (m if isinstance(m, str) else f"{m:.3g}"), f"{r.duration_s:.2f}s"]
            table.add_row(*row, *([r.statement, r.method] if verbose else []))
        console.print(table)
        n_pass = sum(r.passed for r in results)
        console.print(f"{n_pass}/{len(results)} claims PASS in {sum(r.duration_s for r in results):.1f}s")
        for r in results:
            if not r.passed:
                console.print(f"[bold]{r.id}[/]: {r.status} — {r.evidence}")
    if not all(r.passed for r in results):
        raise typer.Exit(code=1)


def register(app: typer.Typer) -> None:
    """Add this command to the ``designkit`` application.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("prove")(prove)
