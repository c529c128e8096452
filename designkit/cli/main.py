"""Entry point of the ``designkit`` command.

Each subcommand lives in its own module ``designkit.cli.<name>`` exposing ``register(app)``.
"""

from __future__ import annotations

import importlib
import importlib.util

import typer

app = typer.Typer(
    name="designkit",
    help="Dynamic output stabilization of state-affine systems: derive, check, certify, simulate.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)



@app.callback()
def _main(
    version: bool = typer.Option(False, "--version", help="Print the designkit version and exit."),
) -> None:
    """designkit: every step of the paper, executable."""
    if version:
        from designkit import __version__

        typer.echo(__version__)
        raise typer.Exit()


_COMMAND_MODULES = (
    "derive",
    "prove",
    "observability",
    "simulate",
    "synthesize",
    "certify",
    "validate",
    "report",
    "check",
)

for _name in _COMMAND_MODULES:
    _mod_name = f"designkit.cli.{_name}"
    if importlib.util.find_spec(_mod_name) is not None:
        importlib.import_module(_mod_name).register(app)


if __name__ == "__main__":  # pragma: no cover
    app()
