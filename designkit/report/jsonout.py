"""Deterministic JSON for ``certificate.json``.

The same inputs must give byte-identical JSON apart from the single ``generated_at`` field:
keys are sorted, floats are rounded to a fixed number of significant digits (so last-bit
differences of BLAS or thread scheduling do not show), non-finite floats become strings
(``"inf"``, ``"-inf"``, ``"nan"``; JSON has no such numbers), and wall-clock timings, which differ
between runs by nature, are moved out of the certificate (they go to ``timings.json``).
"""

from __future__ import annotations

import importlib.metadata as md
import json
import math
import platform
import re
from typing import Any

import numpy as np

from designkit import __version__

__all__ = ["canonical", "dumps", "is_timing_key", "SIG_DIGITS", "versions"]

SIG_DIGITS = 10

_TIMING_RE = re.compile(r"(^|_)(duration|elapsed|wall|walltime|solve_time|time_s|seconds|runtime)(_s)?$"
                        r"|_time_s$|^time_s$|_seconds$|^timings?$")


def is_timing_key(key: str) -> bool:
    """Whether a dict key names a wall-clock measurement (``duration_s``, ``solve_time_s``, …).

    Parameters
    ----------
    key : str
        A dict key.

    Returns
    -------
    bool
        True for timing keys (they go to ``timings.json``, not the certificate).
    """
    return bool(_TIMING_RE.search(key.lower()))


def _round(x: float) -> float | int | str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0.0:
        return 0.0
    r = float(f"{x:.{SIG_DIGITS}g}")
    return r


def canonical(obj: Any, *, drop_timings: bool = True) -> Any:
    """A JSON-ready copy of ``obj`` with rounded floats, str keys, and timings dropped.

    numpy arrays and scalars, tuples, sets (sorted), sympy objects (``str``) and objects with a
    ``to_dict`` method are converted.

    Parameters
    ----------
    obj : Any
        The value.
    drop_timings : bool, optional
        Drop keys for which :func:`is_timing_key` holds.

    Returns
    -------
    Any
        Dicts with str keys, lists, str, int, float (rounded), bool and None.
    """
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            ks = str(k)
            if drop_timings and is_timing_key(ks):
                continue
            out[ks] = canonical(v, drop_timings=drop_timings)
        return out
    if isinstance(obj, (list, tuple)):
        return [canonical(v, drop_timings=drop_timings) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return sorted((canonical(v, drop_timings=drop_timings) for v in obj), key=repr)
    if isinstance(obj, np.ndarray):
        return canonical(obj.tolist(), drop_timings=drop_timings)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _round(float(obj))
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, complex | np.complexfloating):
        return {"re": _round(float(obj.real)), "im": _round(float(obj.imag))}
    if hasattr(obj, "to_dict"):
        return canonical(obj.to_dict(), drop_timings=drop_timings)
    return str(obj)


def dumps(obj: Any) -> str:
    """Deterministic JSON text (sorted keys, 2-space indent, UTF-8 characters kept, newline).

    Parameters
    ----------
    obj : Any
        The value (made :func:`canonical` first).

    Returns
    -------
    str
        The JSON text.
    """
    return json.dumps(canonical(obj), sort_keys=True, indent=2, ensure_ascii=False,
                      allow_nan=False) + "\n"


_VERSION_PACKAGES = ("numpy", "scipy", "sympy", "control", "casadi", "cvxpy", "clarabel", "scs",
                     "numba", "matplotlib", "jinja2", "typer", "rich")


def versions() -> dict[str, str]:
    """designkit, Python and dependency versions (``"not installed"`` where absent).

    Returns
    -------
    dict
        Package name → version string.
    """
    out = {"designkit": __version__, "python": platform.python_version()}
    for name in _VERSION_PACKAGES:
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out
