"""``designkit check certificate.json [--problem F]``: re-verify a written certificate.

Thin: reads the arguments, calls :func:`designkit.analysis.recheck.check_certificate` and prints
its verdicts.  Exit status 0 only when every certificate verifies, 1 when one does not, 2 on bad
input (a file that is not a bounded JSON object, a problem that is not built in and not given).
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from designkit.cli.common import PROBLEM_HELP, console, print_json, user_errors

__all__ = ["check", "register"]


def check(
    certificate: Path = typer.Argument(..., help="The certificate.json to re-verify."),  # noqa: B008
    problem: str = typer.Option(None, "--problem",
                                help=PROBLEM_HELP + " Needed when the certificate's problem is not "
                                "built in."),
    json_out: bool = typer.Option(False, "--json", help="Print the verdicts as JSON."),
) -> None:
    """Re-verify a written certificate.json from its public fields (exit 0 only if all verify).

    JSON keys: certificate (the file), verified (every check verified), checks (one object per
    certificate: name, verified, reason, recomputed).

    Parameters
    ----------
    certificate : Path
        The file written by ``designkit report``.
    problem : str, optional
        The problem file, when the certificate's problem is not built in.
    json_out : bool
        Print ``{"verified", "checks": [...]}`` as JSON instead of one line per certificate.
    """
    # lazy: the re-check imports the certificates (cvxpy, casadi through the laws) off `designkit --help`
    from designkit.analysis.recheck import check_certificate, load_certificate

    with user_errors():
        cert, prob = load_certificate(certificate, problem)
    results = check_certificate(cert, prob)
    ok = bool(results) and all(r.verified for r in results)
    if json_out:
        print_json({"certificate": str(certificate), "verified": ok,
                    "checks": [r.to_dict() for r in results]})
    else:
        for r in results:
            mark = "[green]verified[/]" if r.verified else "[red]not verified[/]"
            console.print(f"{escape(r.name)}: {mark} — {escape(r.reason)}", soft_wrap=True)
        console.print("VERIFIED: every certificate re-checked" if ok else "NOT VERIFIED", soft_wrap=True)
    raise typer.Exit(code=0 if ok else 1)


def register(app: typer.Typer) -> None:
    """Add ``designkit check`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    app.command("check")(check)
