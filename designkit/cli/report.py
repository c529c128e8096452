"""``designkit report``: run the whole pipeline and write the certificate report."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from designkit.cli.common import (
    ALPHA_MAX,
    PROBLEM_HELP,
    check_number,
    check_output_dir,
    console,
    print_json,
    user_errors,
)

STATUS_STYLE = {"PASS": "green", "FAIL": "bold red", "NOT VERIFIED": "yellow",
                "ok": "green", "failed": "bold red", "not built": "yellow",
                "not applicable": "dim"}


def report(
    problem: Annotated[str, typer.Option("--problem", help=PROBLEM_HELP)] = "drone",
    law: Annotated[str, typer.Option(
        "--law", help="'recommended', a law name (paper, baseline, maillot, smooth_step, …) or the "
                      "path of a law JSON file.")] = "recommended",
    alpha: Annotated[float | None, typer.Option(
        "--alpha", help="The drone's observer gain α > 0 of K = (αI + A')C' (default: the observer "
                        "section's recommendation, the maximizer of the decay rate at u_max); for "
                        "another problem α tunes the gain family K(α) = K₀ + αK₁ designed by LMI "
                        "(default its alpha_default) — a design with a fixed gain has no α.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("report"),
    quick: Annotated[bool, typer.Option("--quick", help="Smaller grids and samples in every stage.")] = False,
    cache: Annotated[Path | None, typer.Option(
        "--cache", help="Cache stage results in this directory across runs.")] = None,
    json_out: Annotated[bool, typer.Option(
        "--json", help="Print verdict, paths, sections and claims as JSON (no progress display).")] = False,
    sweep: Annotated[Path | None, typer.Option(
        "--sweep", help="A sweep store (designkit sweep) of this problem, law and observer: the "
                        "semiglobal section shows its (α, ψ) heat maps (not a gate of the verdict).")] = None,
) -> None:
    """Run every stage and write DIR/report.html, DIR/certificate.json and DIR/figures/.

    Exit status 0 when the design (law, observer, α, the set B and ψ) is certified and every
    required claim verified, 1 when the design is not certified or some claim failed or could not
    be verified (also when a step of the design has no solution for the problem: the report says
    which and why), 2 on bad input.  For a problem other than the drone the observer is the gain
    designed by LMI and ``design.certified`` means what ``design.certified_means`` states
    (:data:`designkit.certificates.general.CERTIFIED_MEANS`); the paper's claims are the drone's
    and are not run.  With two usable cores the paper's claims run in a worker process
    beside the stages; DESIGNKIT_REPORT_JOBS=1 keeps everything in one process.

    JSON keys: verified, exit_code, report (path of report.html), certificate (path of
    certificate.json), alpha (value and source), sections (key → status), claims (id, status,
    margin, required, sources), not_verified_because, design (the design block of
    certificate.json).
    """
    # lazy: the report runs every stage (casadi, cvxpy, numba, matplotlib), off `designkit --help`
    from designkit.report.build import ProgressHooks, build_report

    t_start = time.perf_counter()
    progress = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                        TextColumn("{task.fields[status]}"), TimeElapsedColumn(),
                        console=console, transient=False, disable=json_out)
    tasks: dict[str, int] = {}

    def start(key: str, title: str) -> None:
        tasks[key] = progress.add_task(title, total=1, status="")

    def done(key: str, status: str, seconds: float) -> None:
        style = STATUS_STYLE.get(status.split(" (")[0], "yellow")
        progress.update(tasks[key], completed=1, status=f"[{style}]{status}[/] {seconds:.1f}s")

    def claim(name: str, i: int, n: int) -> None:
        t = tasks.get("claims")
        if t is not None:
            progress.update(t, total=n, completed=i, status=f"{name}")

    with user_errors():
        check_number("--alpha", alpha, positive=True, maximum=ALPHA_MAX)
        check_output_dir("--out", out)
        if cache is not None:
            check_output_dir("--cache", cache)
    try:
        with progress:
            res = build_report(problem=problem, law=None if law == "recommended" else law,
                               alpha=alpha, out=out, quick=quick, cache=cache, jobs=None, sweep=sweep,
                               hooks=ProgressHooks(start=start, done=done, claim=claim))
    except (ValueError, FileNotFoundError) as exc:
        typer.echo(f"error: {' '.join(str(exc).split())}", err=True)
        raise typer.Exit(code=2) from None

    if json_out:
        print_json({
            "verified": res.verified,
            "exit_code": res.exit_code,
            "report": str(res.html_path),
            "certificate": str(res.json_path),
            "alpha": res.alpha.to_dict(),
            "sections": {s.key: s.status for s in res.sections},
            "claims": [{k: mc.to_dict()[k] for k in ("id", "status", "margin", "required", "sources")}
                       for mc in res.claims],
            "not_verified_because": res.certificate["not_verified_because"],
            "design": res.certificate.get("design"),
        })
        raise typer.Exit(code=res.exit_code)

    table = Table(title="Claims")
    for col in ("id", "status", "margin", "required", "checked by"):
        table.add_column(col)
    for mc in res.claims:
        d = mc.to_dict()
        m = d["margin"]
        table.add_row(mc.claim.id, f"[{STATUS_STYLE[mc.claim.status]}]{mc.claim.status}[/]",
                      "" if m is None else (m if isinstance(m, str) else f"{m:.3g}"),
                      "yes" if mc.required else "no", ", ".join(mc.sources))
    console.print(table)
    sec = Table(title="Sections")
    for col in ("section", "status", "claims", "time"):
        sec.add_column(col)
    for s in res.sections:
        sec.add_row(s.key, f"[{STATUS_STYLE.get(s.status, 'yellow')}]{s.status}[/]", str(len(s.claims)),
                    f"{s.duration_s:.1f}s" + (" (cached)" if s.cached else ""))
    console.print(sec)
    if res.alpha.value is None:
        console.print(f"α: not applicable ({res.alpha.reason})")
    else:
        console.print(f"α = {res.alpha.value:g} ({res.alpha.source})")
    design = res.certificate.get("design") or {}
    t2 = design.get("theorem2") if design.get("kind") == "designed" else None
    if isinstance(t2, dict) and isinstance(t2.get("alpha_0"), float):
        console.print(f"α₀ = {t2['alpha_0']:.6g} (Theorem 2, Lemma 1 in ‖·‖_P, ψ = {t2.get('psi')}): "
                      + ("α > α₀" if t2.get("alpha_above_alpha_0") else "α ≤ α₀ — rerun with --alpha > α₀"))
    if res.design_certified:
        console.print(f"[bold green]DESIGN CERTIFIED[/]: {design.get('message', '')}")
    else:
        console.print(f"[bold red]DESIGN NOT CERTIFIED[/]: {design.get('message', 'no verdict')}")
    if res.verified:
        console.print("[bold green]VERIFIED[/]: every required claim passed.")
    else:
        console.print("[bold red]NOT VERIFIED[/]: " + "; ".join(res.certificate["not_verified_because"][:6]))
    console.print(f"report: {res.html_path.resolve()}  ({time.perf_counter() - t_start:.1f} s)")
    console.print(f"data:   {res.json_path.resolve()}")
    raise typer.Exit(code=res.exit_code)


def register(app: typer.Typer) -> None:
    """Add this command to the ``designkit`` application.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("report")(report)
