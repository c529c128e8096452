"""A few outward-rounded interval operations on numpy arrays, for the laws' own enclosures.

The feedback layer sits below the certificates layer (whose :mod:`designkit.certificates.intervals`
is the full interval arithmetic), so the laws' ``interval_fn``/``jacobian_interval_fn`` use these:
intervals are pairs ``(lo, hi)`` of float64 arrays; +, −, × compute their end points in IEEE
round-to-nearest (error ≤ ½ ulp) and move them one ulp outward with ``np.nextafter``, so the
result contains the exact image.  NaN end points become ∓∞ (never a false narrow interval).
Transcendental functions (``exp``, ``tanh``) are not correctly rounded by libm; their enclosures
widen by a relative ``TRANSCENDENTAL_PAD`` (libm's tanh/exp are within a few ulp, the pad is
≈ 450 ulp).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Ivl", "add", "sub", "mul", "sqr", "scale", "const", "TRANSCENDENTAL_PAD"]

Ivl = tuple[np.ndarray, np.ndarray]

#: relative widening of end points computed by libm (exp, tanh)
TRANSCENDENTAL_PAD = 1e-13

_INF = np.inf


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -_INF)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, _INF)


def _clean(lo: np.ndarray, hi: np.ndarray) -> Ivl:
    return np.where(np.isnan(lo), -_INF, lo), np.where(np.isnan(hi), _INF, hi)


def const(v: float, like: np.ndarray) -> Ivl:
    """The point interval [v, v] (v a float, exactly representable) shaped like ``like``.

    Parameters
    ----------
    v : float
        The value.
    like : ndarray
        An array of the wanted shape.

    Returns
    -------
    (ndarray, ndarray)
        [v, v].
    """
    a = np.full(np.shape(like), float(v))
    return a, a.copy()


def _outward(lo: np.ndarray, hi: np.ndarray) -> Ivl:
    """End points ``lo``, ``hi`` computed in round-to-nearest, moved one ulp outward (NaN → ∓∞)."""
    return _clean(_down(lo), _up(hi))


# inf − inf and 0·inf give NaN end points, which _outward turns into ∓∞; overflow gives ±inf: both
# are the enclosure's business, not a warning
_quiet = np.errstate(invalid="ignore", over="ignore")


@_quiet
def add(a: Ivl, b: Ivl) -> Ivl:
    """[a] + [b] = [a₀ + b₀, a₁ + b₁], outward rounded.

    Parameters
    ----------
    a : (ndarray, ndarray)
        The first summand.
    b : (ndarray, ndarray)
        The second summand.

    Returns
    -------
    (ndarray, ndarray)
        An enclosure of a + b.
    """
    return _outward(a[0] + b[0], a[1] + b[1])


@_quiet
def sub(a: Ivl, b: Ivl) -> Ivl:
    """[a] − [b] = [a₀ − b₁, a₁ − b₀], outward rounded.

    Parameters
    ----------
    a : (ndarray, ndarray)
        The minuend.
    b : (ndarray, ndarray)
        The subtrahend.

    Returns
    -------
    (ndarray, ndarray)
        An enclosure of a − b.
    """
    return _outward(a[0] - b[1], a[1] - b[0])


@_quiet
def mul(a: Ivl, b: Ivl) -> Ivl:
    """[a] × [b], outward rounded: the hull of the four products of end points.

    Parameters
    ----------
    a : (ndarray, ndarray)
        The first factor.
    b : (ndarray, ndarray)
        The second factor.

    Returns
    -------
    (ndarray, ndarray)
        An enclosure of a b.
    """
    p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
    hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
    return _outward(lo, hi)


def scale(c: float, a: Ivl) -> Ivl:
    """c [a] for a float c, outward rounded.

    Parameters
    ----------
    c : float
        The factor.
    a : (ndarray, ndarray)
        The interval.

    Returns
    -------
    (ndarray, ndarray)
        An enclosure of c a.
    """
    return mul(const(c, a[0]), a)


@_quiet
def sqr(a: Ivl) -> Ivl:
    """[a]² (never negative), outward rounded.

    Parameters
    ----------
    a : (ndarray, ndarray)
        The interval.

    Returns
    -------
    (ndarray, ndarray)
        An enclosure of a².
    """
    lo, hi = a
    m_lo = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    m_hi = np.maximum(np.abs(lo), np.abs(hi))
    return _clean(np.maximum(_down(m_lo * m_lo), 0.0), _up(m_hi * m_hi))
