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

__all__ = ["console", "err_console", "to_jsonable", "print_json", "user_errors", "PROBLEM_HELP",
           "resolve_inputs", "run_with_json"]

console = Console()
err_console = Console(stderr=True)

PROBLEM_HELP = "Built-in problem name ('drone') or path of a TOML problem file."


def resolve_inputs(problem: str, law: str | None = None, *, u_max: float | None = None,
                   with_law: bool = True) -> tuple[Any, Any, str]:
    """The ``--problem`` (and ``--law``) of every command, resolved by the one resolver.

    Parameters
    ----------
    problem : str
        The ``--problem`` option (see :func:`designkit.report.inputs.resolve_problem`).
    law : str or None, optional
        The ``--law`` option (see :func:`designkit.report.inputs.resolve_law`).
    u_max : float or None, optional
        The ``--u-max`` option of the built-in drone.
    with_law : bool, optional
        Resolve the law too (False: the law and its source are None and "").

    Returns
    -------
    tuple
        (Problem, FeedbackLaw or None, where the law came from).

    Raises
    ------
    ValueError
        One line naming the bad option (``--problem``, ``--u-max`` or ``--law``).
    """
    # lazy: the resolvers import the feedback laws, and with them casadi, off `designkit --help`
    from designkit.report.inputs import resolve_law, resolve_problem

    prob = resolve_problem(problem, u_max=u_max)
    if not with_law:
        return prob, None, ""
    try:
        lw, src = resolve_law(law, prob)
    except ValueError as exc:  # name the option, once
        msg = str(exc)
        raise ValueError(msg if msg.startswith("--law") else f"--law: {msg}") from None
    return prob, lw, src


def to_jsonable(obj: Any) -> Any:
    """Recursively convert numpy arrays/scalars, sympy objects and non-finite floats for JSON.

    Non-finite floats become ``null`` (JSON has no NaN).

    Parameters
    ----------
    obj : Any
        The value to convert.

    Returns
    -------
    Any
        Dicts, lists, str, int, float, bool and None only.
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
    """Print ``data`` as indented JSON on stdout.

    Parameters
    ----------
    data : Any
        Converted by :func:`to_jsonable` first.
    """
    sys.stdout.write(json.dumps(to_jsonable(data), indent=2, sort_keys=False) + "\n")


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn ValueError/FileNotFoundError/KeyError into a one-line message and exit status 2.

    Yields
    ------
    None
        The body runs inside; a bad-input exception leaves with ``typer.Exit(2)``.
    """
    try:
        yield
    except (ValueError, FileNotFoundError, KeyError) as exc:
        err_console.print(f"[bold red]error:[/] {escape(str(exc))}")
        raise typer.Exit(code=2) from None


def run_with_json(json_flag: bool, compute: Callable[[], dict[str, Any]],
                  show: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    """Compute a result dict under :func:`user_errors`, then print it as JSON or with ``show``.

    Parameters
    ----------
    json_flag : bool
        Print JSON instead of calling ``show``.
    compute : callable
        ``compute() -> dict``; its bad-input errors exit with status 2.
    show : callable
        ``show(data)``: the human-readable output.

    Returns
    -------
    dict
        The computed data.
    """
    with user_errors():
        data = compute()
    if json_flag:
        print_json(data)
    else:
        show(data)
    return data
