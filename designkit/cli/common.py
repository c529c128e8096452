"""Shared pieces of the CLI: problem option, JSON output, error handling."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape

__all__ = ["console", "err_console", "to_jsonable", "print_json", "user_errors", "PROBLEM_HELP"]

console = Console()
err_console = Console(stderr=True)

PROBLEM_HELP = "Built-in problem name ('drone') or path of a TOML problem file."


def to_jsonable(obj: Any) -> Any:
    """Recursively convert numpy arrays/scalars, sympy objects and non-finite floats for JSON.

    Non-finite floats become ``null`` (JSON has no NaN).
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if obj is None or isinstance(obj, str):
        return obj
    if hasattr(obj, "to_dict"):
        return to_jsonable(obj.to_dict())
    return str(obj)


def print_json(data: Any) -> None:
    """Print ``data`` as indented JSON on stdout."""
    sys.stdout.write(json.dumps(to_jsonable(data), indent=2, sort_keys=False) + "\n")


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn ValueError/FileNotFoundError into a one-line message and exit status 2."""
    try:
        yield
    except (ValueError, FileNotFoundError, KeyError) as exc:
        err_console.print(f"[bold red]error:[/] {escape(str(exc))}")
        raise typer.Exit(code=2) from None


def run_with_json(json_flag: bool, compute: Callable[[], dict[str, Any]],
                  show: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    """Compute a result dict under :func:`user_errors`, then print it as JSON or with ``show``."""
    with user_errors():
        data = compute()
    if json_flag:
        print_json(data)
    else:
        show(data)
    return data
