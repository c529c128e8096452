"""Shared pieces of the CLI: problem option, JSON output, error handling."""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape

__all__ = ["ALPHA_MAX", "NUMBER_MAX", "console", "err_console", "to_jsonable", "print_json", "user_errors",
           "PROBLEM_HELP",
           "resolve_inputs", "run_with_json"]

console = Console()
err_console = Console(stderr=True)

PROBLEM_HELP = "Built-in problem name ('drone', 'rotor', 'oscillator') or path of a TOML problem file."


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

    check_number("--u-max", u_max, positive=True)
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
    except (ValueError, KeyError, OSError, OverflowError, RecursionError) as exc:
        err_console.print(f"[bold red]error:[/] {escape(one_line(exc))}", soft_wrap=True, highlight=False)
        raise typer.Exit(code=2) from None


def one_line(exc: BaseException, limit: int = 400) -> str:
    """An exception as one line of at most ``limit`` characters (never the input echoed back whole).

    Parameters
    ----------
    exc : BaseException
        The error.
    limit : int
        The longest message printed.

    Returns
    -------
    str
        Its message with line breaks joined, cut in the middle when longer than ``limit``.
    """
    if isinstance(exc, RecursionError):
        return "the input is nested too deeply"
    if isinstance(exc, OSError) and not isinstance(exc, FileNotFoundError) and exc.strerror:
        name = str(exc.filename)[:120] if exc.filename else ""
        return f"{name}: {exc.strerror}" if name else exc.strerror
    text = " ".join(part.strip() for part in str(exc).splitlines() if part.strip())
    if isinstance(exc, KeyError) and text.startswith(("'", '"')):
        text = f"missing key {text}"
    text = text or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 40] + " … " + text[-37:]


ALPHA_MAX = 1e6
"""The largest observer gain α an option accepts (beyond it the error dynamics are stiff past
float64 and every certificate fails for numerical reasons, not for the mathematics)."""


NUMBER_MAX = 1e7
"""The largest magnitude a real-valued option accepts (horizons, radii, levels, tolerances, initial
states): beyond it a computation is meaningless in float64 or runs for hours."""


def check_number(name: str, value: Any, *, positive: bool = False, nonneg: bool = False,
                 finite: bool = True, integer: bool = False, minimum: float | None = None,
                 maximum: float | None = None) -> None:
    """Refuse a numeric option outside its domain, before any computation (a ValueError: exit 2).

    Parameters
    ----------
    name : str
        The option, e.g. ``"--rho-in"``.
    value : int, float or None
        Its value; None (not given) passes.
    positive, nonneg : bool
        Require value > 0, resp. ≥ 0.
    finite : bool
        Require a finite value (no nan, inf).
    integer : bool
        Require an integer.
    minimum, maximum : float, optional
        Inclusive bounds.

    Raises
    ------
    ValueError
        ``"<name> must be ...; got <value>"``.
    """
    if value is None:
        return
    if isinstance(value, float) and math.isnan(value):
        raise ValueError(f"{name} must be a number; got nan")
    if finite and isinstance(value, float) and math.isinf(value):
        raise ValueError(f"{name} must be finite; got {value}")
    if integer and not isinstance(value, int):
        raise ValueError(f"{name} must be an integer; got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"{name} must be > 0; got {value}")
    if nonneg and not value >= 0:
        raise ValueError(f"{name} must be ≥ 0; got {value}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be ≥ {minimum:g}; got {value}")
    if maximum is None and not integer and abs(value) > NUMBER_MAX:
        raise ValueError(f"{name} must have magnitude ≤ {NUMBER_MAX:g}; got {str(value)[:40]}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be ≤ {maximum:g}; got {str(value)[:40]}")


def check_seed(name: str, value: int | None) -> None:
    """A random seed: an integer in [0, 2⁶³) (numpy's generators refuse others deep inside).

    Parameters
    ----------
    name : str
        The option.
    value : int or None
        The seed.

    Raises
    ------
    ValueError
        Outside [0, 2⁶³).
    """
    if value is not None and not 0 <= value < 2**63:
        raise ValueError(f"{name} must be an integer in [0, 2**63); got {str(value)[:40]}")


def exclusive(**given: Any) -> None:
    """Refuse mutually exclusive options given together (``exclusive(**{"--x0": x0, "--z0": z0})``).

    Parameters
    ----------
    **given : Any
        Option name → value; None means "not given".

    Raises
    ------
    ValueError
        When more than one is given.
    """
    names = [k for k, v in given.items() if v is not None]
    if len(names) > 1:
        raise ValueError(f"{' and '.join(names)} are mutually exclusive: give one")


def check_output_path(name: str, path: str | None, suffixes: tuple[str, ...] | None = None) -> None:
    """Check a file the command will write, before the computation (not after minutes of work).

    Parameters
    ----------
    name : str
        The option (``"--plot"``).
    path : str or None
        The file; None passes.
    suffixes : tuple of str, optional
        Allowed suffixes (lower case, with the dot).

    Raises
    ------
    ValueError
        An empty or over-long path, a wrong suffix, a directory, a parent that does not exist or is
        not a writable directory, or a path under /proc, /sys, /dev.
    """
    if path is None:
        return
    if not path or len(path) > 1024 or "\x00" in path:
        raise ValueError(f"{name} must be a file path of at most 1024 characters; got {path[:60]!r}…")
    p = Path(path)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise ValueError(f"{name} must end in {', '.join(suffixes)}; got {path[:120]!r}")
    try:
        resolved = p.expanduser().resolve(strict=False)
    except (OSError, RuntimeError) as exc:
        raise ValueError(f"{name}: {path[:120]!r} cannot be resolved ({exc.__class__.__name__})") from None
    if any(part in ("proc", "sys", "dev") for part in resolved.parts[1:2]):
        raise ValueError(f"{name}: {path[:120]!r} is under /{resolved.parts[1]}, not a place for output "
                         "files")
    if any(len(part) > 255 for part in resolved.parts):
        raise ValueError(f"{name}: a path component of {path[:60]!r}… is longer than 255 characters")
    if resolved.is_dir():
        raise ValueError(f"{name}: {path[:120]!r} is a directory; give a file name")
    parent = resolved.parent
    if not parent.is_dir():
        raise ValueError(f"{name}: the directory {str(parent)[:120]!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{name}: the directory {str(parent)[:120]!r} is not writable")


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


def check_output_dir(name: str, path: Path | str) -> None:
    """Check a directory the command will create or fill, before the computation.

    Parameters
    ----------
    name : str
        The option (``"--out"``).
    path : Path or str
        The directory (it may not exist yet; its nearest existing ancestor must be a writable
        directory).

    Raises
    ------
    ValueError
        An over-long path, an existing file in its place, a path under /proc, /sys, /dev, or no
        writable existing ancestor.
    """
    text = str(path)
    if not text or len(text) > 1024 or "\x00" in text:
        raise ValueError(f"{name} must be a directory path of at most 1024 characters; got {text[:60]!r}")
    try:
        resolved = Path(text).expanduser().resolve(strict=False)
    except (OSError, RuntimeError) as exc:
        raise ValueError(f"{name}: {text[:120]!r} cannot be resolved ({exc.__class__.__name__})") from None
    if resolved.parts[1:2] and resolved.parts[1] in ("proc", "sys", "dev"):
        raise ValueError(f"{name}: {text[:120]!r} is under /{resolved.parts[1]}, not a place for output")
    if any(len(part) > 255 for part in resolved.parts):
        raise ValueError(f"{name}: a path component of {text[:60]!r}… is longer than 255 characters")
    if resolved.exists() and not resolved.is_dir():
        raise ValueError(f"{name}: {text[:120]!r} exists and is not a directory")
    anc = resolved
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir() or not os.access(anc, os.W_OK):
        raise ValueError(f"{name}: {str(anc)[:120]!r} is not a writable directory")
