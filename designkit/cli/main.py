"""Entry point of the ``designkit`` command.

Each subcommand lives in its own module ``designkit.cli.<name>`` exposing ``register(app)``,
imported statically here.  The command modules import only typer and rich at module level; each
command imports the library it runs when it runs (a ``# lazy:`` import), so ``designkit --help``
never loads casadi, cvxpy, numba or matplotlib.
"""

from __future__ import annotations

import typer

from designkit import __version__
from designkit.cli import (
    certify,
    check,
    derive,
    observability,
    prove,
    report,
    simulate,
    sweep,
    synthesize,
    validate,
)

app = typer.Typer(
    name="designkit",
    help="Dynamic output stabilization of state-affine systems: derive, check, certify, simulate.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(__version__)
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(False, "--version", is_eager=True, callback=_version,
                                 help="Print the designkit version and exit."),
) -> None:
    """designkit: every step of the paper, executable."""


for _module in (derive, prove, observability, simulate, synthesize, certify, validate, report, sweep, check):
    _module.register(app)


if __name__ == "__main__":  # pragma: no cover
    app()
