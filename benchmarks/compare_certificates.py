"""Compare two ``certificate.json`` files, ignoring only what differs between identical runs.

Usage::

    python benchmarks/compare_certificates.py BEFORE/certificate.json AFTER/certificate.json

Ignored: the top-level ``generated_at`` timestamp and every key that names a wall-clock timing
(the report's own rule, :func:`designkit.report.jsonout.is_timing_key`: ``duration_s``,
``solve_time_s``, ``elapsed_s``, …; the report already moves those to ``timings.json``, so in
practice this only guards against a regression there).  Everything else — every float to its last
digit, every string, every list order — must be equal.  Each differing path is printed as
``path: before != after``; the exit status is 0 when the files agree, 1 when they differ and 2 on
unreadable input.

This is how the architecture refactor of issue 12 was checked to leave the certificate unchanged.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from designkit.report.jsonout import is_timing_key

IGNORED_TOP_LEVEL = ("generated_at",)


def differences(a: Any, b: Any, path: str = "$") -> list[str]:
    """Every path at which the JSON values ``a`` and ``b`` differ (timings and timestamp ignored).

    Parameters
    ----------
    a, b : Any
        Two JSON values (as loaded by :func:`json.loads`).
    path : str
        The JSONPath-like prefix of ``a`` and ``b`` (``"$"`` at the root).

    Returns
    -------
    list of str
        One line ``path: repr(a) != repr(b)`` per difference, in document order; empty when equal.
    """
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in list(a) + [k for k in b if k not in a]:
            if is_timing_key(str(k)) or (path == "$" and k in IGNORED_TOP_LEVEL):
                continue
            sub = f"{path}.{k}"
            if k not in a:
                out.append(f"{sub}: <missing> != {b[k]!r:.200}")
            elif k not in b:
                out.append(f"{sub}: {a[k]!r:.200} != <missing>")
            else:
                out.extend(differences(a[k], b[k], sub))
        return out
    if isinstance(a, list) and isinstance(b, list):
        out = []
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} != {len(b)}")
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            out.extend(differences(x, y, f"{path}[{i}]"))
        return out
    # bool is an int in Python: compare types too, so that true != 1
    if type(a) is not type(b) or a != b:
        return [f"{path}: {a!r:.200} != {b!r:.200}"]
    return []


def main(argv: list[str]) -> int:
    """Compare the two files named in ``argv``; print the differences; return the exit status.

    Parameters
    ----------
    argv : list of str
        ``[before, after]``: paths of two ``certificate.json`` files.

    Returns
    -------
    int
        0 when equal, 1 when they differ, 2 on bad arguments or unreadable files.
    """
    if len(argv) != 2:
        print("usage: compare_certificates.py BEFORE.json AFTER.json", file=sys.stderr)
        return 2
    docs = []
    for name in argv:
        try:
            docs.append(json.loads(Path(name).read_text(encoding="utf-8")))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            print(f"error: cannot read {name}: {exc}", file=sys.stderr)
            return 2
    diffs = differences(docs[0], docs[1])
    for d in diffs:
        print(d)
    print(f"{len(diffs)} difference(s) between {argv[0]} and {argv[1]} "
          "(ignoring generated_at and timing keys)")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
