"""Exact rational arithmetic for re-verifying certificates (sympy's field ℚ = ``QQ``).

A numerical SDP returns floating-point Gram matrices.  Re-verification rounds them to rationals
and decides positive semidefiniteness *exactly*, by a symmetric Gaussian elimination (LDLᵀ)
over ℚ: a symmetric Q is PSD iff every pivot is ≥ 0 and a zero pivot has a zero row in the
current Schur complement.  Nothing here calls a solver.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from sympy import QQ

__all__ = ["to_qq", "qq_matrix", "exact_psd", "ExactPSD", "qq_to_float"]


def to_qq(x: Any, max_den: int | None = None) -> Any:
    """The rational ``x`` as an element of sympy's QQ (floats exactly, or limited denominator)."""
    if isinstance(x, Fraction):
        f = x
    elif isinstance(x, (int, np.integer)):
        return QQ(int(x))
    elif isinstance(x, (float, np.floating)):
        f = Fraction(float(x))
    else:
        try:
            q = QQ.convert(x)
        except Exception:  # noqa: BLE001 - fall back to the float route
            f = Fraction(float(x))
        else:
            if max_den is None:
                return q
            f = Fraction(int(q.numerator), int(q.denominator))
    if max_den is not None:
        f = f.limit_denominator(max_den)
    return QQ(f.numerator, f.denominator)


def qq_to_float(x: Any) -> float:
    """Nearest float of a QQ element."""
    return float(QQ.to_sympy(x))


def qq_matrix(a: Any, max_den: int | None = None, symmetrize: bool = False) -> list[list[Any]]:
    """A nested list of QQ elements from a 2-D array; optionally the exact symmetric part."""
    arr = np.asarray(a, dtype=float)
    m = [[to_qq(v, max_den) for v in row] for row in arr]
    if symmetrize:
        n = len(m)
        half = QQ(1, 2)
        for i in range(n):
            for j in range(i + 1, n):
                s = (m[i][j] + m[j][i]) * half
                m[i][j] = s
                m[j][i] = s
    return m


@dataclass(frozen=True)
class ExactPSD:
    """Outcome of an exact PSD test: ``psd``, the smallest positive pivot, the rank and why not."""

    psd: bool
    min_pivot: float
    rank: int
    reason: str = ""


def exact_psd(q: Sequence[Sequence[Any]]) -> ExactPSD:
    """Decide Q ⪰ 0 exactly over ℚ by symmetric elimination (LDLᵀ with zero-pivot handling).

    ``q`` must be square with QQ entries and exactly symmetric.  Returns the smallest positive
    pivot (a float, for the margin); ``psd=False`` with the reason otherwise.
    """
    n = len(q)
    a = [list(row) for row in q]
    for i in range(n):
        if len(a[i]) != n:
            return ExactPSD(False, float("nan"), 0, "matrix is not square")
        for j in range(i + 1, n):
            if a[i][j] != a[j][i]:
                return ExactPSD(False, float("nan"), 0, f"not symmetric at ({i}, {j})")
    zero = QQ(0)
    min_piv = float("inf")
    rank = 0
    for k in range(n):
        piv = a[k][k]
        if piv < zero:
            return ExactPSD(False, qq_to_float(piv), rank, f"negative pivot {qq_to_float(piv):.3e} at {k}")
        if piv == zero:
            for j in range(k + 1, n):
                if a[k][j] != zero:
                    return ExactPSD(False, 0.0, rank, f"zero pivot at {k} with a non-zero row")
            continue
        rank += 1
        min_piv = min(min_piv, qq_to_float(piv))
        row = a[k]
        for i in range(k + 1, n):
            if row[i] == zero:
                continue
            f = row[i] / piv
            ai = a[i]
            for j in range(i, n):
                if row[j] != zero:
                    ai[j] -= f * row[j]
            for j in range(i + 1, n):
                a[j][i] = ai[j]
    return ExactPSD(True, min_piv if rank else 0.0, rank)
