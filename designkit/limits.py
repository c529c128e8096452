"""Explicit resource limits, checked before any solver or symbolic computation starts.

A problem file is 30 kB of text, but a 200 × 200 system makes the observer SDPs of
:mod:`designkit.certificates.observer` need tens of GiB, and a 6 × 6 system makes the symbolic
determinant of :func:`designkit.observability.singular_inputs` run for minutes.  These limits turn
such inputs into a one-line :class:`LimitError` (a ``ValueError``, so the CLI exits with status 2)
*before* the work starts, instead of an out-of-memory kill or a hang.

The limits are module-level defaults collected in :data:`LIMITS`.  Raise one for a session with
:func:`set_limits` (``set_limits(max_dimension=40)``) or for a process with the environment
variable ``DESIGNKIT_LIMIT_<NAME>`` (``DESIGNKIT_LIMIT_MAX_DIMENSION=40``), read when this module
is first imported.  The defaults are sized so that every check passes on the 2-core, 24 GiB
machine designkit is benchmarked on within about a minute (README, "Security and limits").

==========================  ========  =======================================================
name                        default   what it bounds
==========================  ========  =======================================================
``max_dimension``           12        n, the state dimension of (5)
``max_outputs``             12        p, the rows of C
``max_symbolic_dimension``  5         n for the symbolic det / rank computations (singular set)
``max_degree``              16        total degree of a polynomial (relations, SOS V, cell ρ)
``max_sdp_size``            400       side of the largest PSD block of one SDP (n·vertices ...)
``max_sdp_variables``       20000     scalar decision variables of one SDP
``max_cells``               200000    leaves of an interval cell subdivision
``max_expression_length``   2000      characters of one expression string
``max_expression_nodes``    500       nodes of its Python syntax tree
``max_expression_depth``    40        nesting depth of that tree
``max_exponent``            32        |k| of an integer power ``e**k``
``max_integer_digits``      30        digits of an integer literal (and of a number's value)
``max_number_digits``       2000      digits of an exact rational produced while building
``max_file_bytes``          1000000   size of a problem, law, cache or certificate file
``max_json_depth``          32        nesting depth of a JSON or TOML document
``max_samples``             10000000  trajectories / samples requested from one command
==========================  ========  =======================================================
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import Any

__all__ = ["LIMITS", "LimitError", "Limits", "check_limit", "json_depth", "set_limits"]


class LimitError(ValueError):
    """A size limit of :mod:`designkit.limits` was exceeded (a ``ValueError``: CLI exit 2)."""


@dataclass(frozen=True)
class Limits:
    """The resource limits; every field is a positive integer (the module table says what it bounds).

    Attributes
    ----------
    max_dimension : int
        State dimension n of (5).
    max_outputs : int
        Output count p (rows of C).
    max_symbolic_dimension : int
        n for exact symbolic determinants and ranks (the singular input set).
    max_degree : int
        Total degree of a polynomial (relations, V).
    max_sdp_size : int
        Side of the largest PSD block of one SDP.
    max_sdp_variables : int
        Scalar decision variables of one SDP.
    max_cells : int
        Leaves of an interval cell subdivision.
    max_expression_length : int
        Characters of one expression string.
    max_expression_nodes : int
        Syntax-tree nodes of one expression (and entries of one list of expressions).
    max_expression_depth : int
        Nesting depth of one expression.
    max_exponent : int
        |k| of an integer power.
    max_integer_digits : int
        Digits of an integer literal, and the decimal exponent bound of any number read.
    max_number_digits : int
        Digits of an exact rational built while parsing.
    max_file_bytes : int
        Size of a problem, law, cache or certificate file.
    max_json_depth : int
        Nesting depth of a JSON document.
    max_samples : int
        Trajectories or samples requested by one command.
    """

    max_dimension: int = 12
    max_outputs: int = 12
    max_symbolic_dimension: int = 5
    max_degree: int = 16
    max_sdp_size: int = 400
    max_sdp_variables: int = 20_000
    max_cells: int = 200_000
    max_expression_length: int = 2_000
    max_expression_nodes: int = 500
    max_expression_depth: int = 40
    max_exponent: int = 32
    max_integer_digits: int = 30
    max_number_digits: int = 2_000
    max_file_bytes: int = 1_000_000
    max_json_depth: int = 32
    max_samples: int = 10_000_000


def _from_environment() -> Limits:
    values: dict[str, int] = {}
    for f in dataclasses.fields(Limits):
        raw = os.environ.get(f"DESIGNKIT_LIMIT_{f.name.upper()}")
        if raw is None:
            continue
        try:
            v = int(raw)
        except ValueError:
            raise LimitError(f"DESIGNKIT_LIMIT_{f.name.upper()} must be a positive integer; "
                             f"got {raw[:40]!r}") from None
        if v <= 0:
            raise LimitError(f"DESIGNKIT_LIMIT_{f.name.upper()} must be a positive integer; got {v}")
        values[f.name] = v
    return Limits(**values)


LIMITS: Limits = _from_environment()
"""The limits in force (replace them with :func:`set_limits`)."""


def set_limits(**changes: int) -> Limits:
    """Replace some limits for the rest of the process and return the previous ones.

    Parameters
    ----------
    **changes : int
        New positive values by field name of :class:`Limits` (``max_dimension=40``).

    Returns
    -------
    Limits
        The limits in force before the call (pass their fields back to restore them).

    Raises
    ------
    ValueError
        For an unknown name or a value that is not a positive integer.
    """
    global LIMITS
    known = {f.name for f in dataclasses.fields(Limits)}
    for k, v in changes.items():
        if k not in known:
            raise ValueError(f"unknown limit {k!r}; known: {sorted(known)}")
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise ValueError(f"limit {k} must be a positive integer; got {v!r}")
    old = LIMITS
    LIMITS = dataclasses.replace(LIMITS, **changes)
    return old


def check_limit(name: str, value: int, what: str) -> None:
    """Raise :class:`LimitError` when ``value`` exceeds the limit ``name``.

    Parameters
    ----------
    name : str
        A field of :class:`Limits` (``"max_dimension"``).
    value : int
        The size about to be used.
    what : str
        What the size is, for the message (``"state dimension n of the problem"``).

    Raises
    ------
    LimitError
        ``"<what> is <value>, above the limit <name> = <limit> (raise it with
        DESIGNKIT_LIMIT_<NAME> or designkit.limits.set_limits)"``.
    """
    limit = getattr(LIMITS, name)
    if value > limit:
        raise LimitError(f"{what} is {value}, above the limit {name} = {limit} (raise it with "
                         f"DESIGNKIT_LIMIT_{name.upper()}=... or designkit.limits.set_limits)")


def json_depth(obj: Any, limit: int | None = None) -> int:
    """Nesting depth of a parsed JSON/TOML value, computed without recursion.

    Parameters
    ----------
    obj : Any
        A value made of dicts, lists and scalars.
    limit : int, optional
        Stop and return ``limit + 1`` as soon as the depth exceeds it (default: no early stop).

    Returns
    -------
    int
        0 for a scalar, 1 for a flat list or dict, and so on.
    """
    stack: list[tuple[Any, int]] = [(obj, 0)]
    deepest = 0
    while stack:
        item, d = stack.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, list | tuple):
            children = item
        else:
            continue
        deepest = max(deepest, d + 1)
        if limit is not None and deepest > limit:
            return limit + 1
        stack.extend((c, d + 1) for c in children)
    return deepest


def read_user_text(path: Any, what: str = "file") -> str:
    """Read a user's file as UTF-8 text, bounded by ``max_file_bytes``.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What the file is, for messages (``"law file"``).

    Returns
    -------
    str
        Its text.

    Raises
    ------
    FileNotFoundError
        When ``path`` is not an existing regular file.
    ValueError
        When it is larger than the limit, unreadable, or not UTF-8 (one line, naming the file).
    """
    from pathlib import Path

    p = Path(path)
    label = _short(str(p), 1024)
    try:
        is_file = p.is_file()
        size = p.stat().st_size if is_file else 0
    except OSError as exc:  # a name too long, a loop of links, ...
        raise ValueError(f"{what} {label}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    if not is_file:
        raise FileNotFoundError(f"{what} not found: {label}")
    check_limit("max_file_bytes", size, f"the size in bytes of {what} {label}")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{what} {label}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {label}: not UTF-8 text (byte {exc.start})") from None


def parse_json(text: str, source: str = "JSON") -> Any:
    """Parse JSON text from a user file: bounded nesting, no NaN/Infinity, one-line errors.

    Parameters
    ----------
    text : str
        The JSON text.
    source : str
        The file name, for messages.

    Returns
    -------
    Any
        The parsed value.

    Raises
    ------
    ValueError
        For invalid JSON, a nesting depth above ``max_json_depth`` (checked on the text before the
        parser recurses), or the non-standard constants ``NaN``, ``Infinity``.
    """
    import json

    check_limit("max_file_bytes", len(text), f"the size of {_short(source)}")
    depth, deepest, in_str, esc = 0, 0, False, False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    check_limit("max_json_depth", deepest, f"the nesting depth of {_short(source)}")

    def _no_constant(name: str) -> Any:
        raise ValueError(f"{_short(source)}: {name} is not a JSON number")

    def _int(digits: str) -> int:
        check_limit("max_integer_digits", len(digits.lstrip("-")),
                    f"the digits of an integer in {_short(source)}")
        return int(digits)

    try:
        return json.loads(text, parse_constant=_no_constant, parse_int=_int)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{_short(source)}: not valid JSON: {exc.msg} (line {exc.lineno}, "
                         f"column {exc.colno})") from None
    except RecursionError:
        raise LimitError(f"{_short(source)}: nested too deeply") from None


def _short(text: str, n: int = 120) -> str:
    """``text`` cut to ``n`` characters (error messages never echo a whole input back)."""
    text = text.replace("\n", "\\n")
    return text if len(text) <= n else text[: n - 15] + "…" + text[-14:]
