"""Vectorized interval arithmetic with outward rounding, and a sympy → interval compiler.

An :class:`Interval` holds two float64 arrays ``lo ≤ hi`` (any common shape: one interval per
cell of a cover).  Every operation computes its end points in round-to-nearest IEEE arithmetic
(error ≤ ½ ulp for +, −, ×, ÷ and √, which IEEE 754 rounds correctly) and then moves the lower
end one ulp down and the upper end one ulp up with ``np.nextafter``; the result therefore
contains the exact real image of the argument intervals.  Powers are built from products, so
they are rigorous too.  NaN end points (e.g. from 0 × ∞ in an unbounded enclosure) are turned
into the whole line, never into a false narrow interval.

:func:`compile_interval` turns a sympy expression built from +, ×, integer and half-integer
powers, ``sqrt`` and ``Abs`` (what the Lyapunov functions of :mod:`designkit.certificates.cells`
use) into a function of :class:`Interval` arguments; anything else raises ``ValueError`` naming
the unsupported node.  :func:`compile_mpmath_iv` builds the same function on ``mpmath.iv``
intervals (a different, arbitrary-precision implementation with its own directed rounding), which
is what the certificates' ``verify()`` uses.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from designkit.expressions import as_expression

__all__ = ["Interval", "compile_interval", "compile_mpmath_iv", "const_interval", "centered"]

_INF = np.inf



def _number(value: object) -> sp.Expr:
    """A numeric constant (int, float, numpy scalar) as sympy; never sympify text."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"expected a number; got {type(value).__name__}")
    return sp.Integer(int(value)) if isinstance(value, int | np.integer) else sp.Float(float(value))


def _expr(e: object) -> sp.Expr:
    """An expression to compile: a sympy object, a number, or a formula string (whitelist parser)."""
    if isinstance(e, sp.Basic):
        return e
    if isinstance(e, str):
        return as_expression(e, None, where="expression")
    return _number(e)

def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -_INF)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, _INF)


def _clean(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo = np.where(np.isnan(lo), -_INF, lo)
    hi = np.where(np.isnan(hi), _INF, hi)
    return lo, hi


@dataclass(frozen=True, eq=False)
class Interval:
    """Arrays of closed intervals [lo, hi] (vectorized, outward-rounded arithmetic).

    Attributes
    ----------
    lo : ndarray
        Lower ends.
    hi : ndarray
        Upper ends.
    """

    lo: np.ndarray
    hi: np.ndarray

    @staticmethod
    def point(x: Any) -> Interval:
        """The degenerate interval [x, x] (x exactly representable: it is a float already).

        Parameters
        ----------
        x : ndarray
            The values.

        Returns
        -------
        Interval
            [x, x].
        """
        a = np.asarray(x, dtype=float)
        return Interval(a, a)

    @staticmethod
    def make(lo: Any, hi: Any) -> Interval:
        """The interval [lo, hi], checked.

        Parameters
        ----------
        lo, hi : array_like
            Lower and upper ends (lo ≤ hi elementwise).

        Returns
        -------
        Interval
            [lo, hi].

        Raises
        ------
        ValueError
            If some lo > hi.
        """
        lo_a = np.asarray(lo, dtype=float)
        hi_a = np.asarray(hi, dtype=float)
        if np.any(lo_a > hi_a):
            raise ValueError("Interval.make needs lo <= hi")
        return Interval(lo_a, hi_a)

    # -- basic arithmetic ----------------------------------------------------------------------
    def __add__(self, o: Any) -> Interval:
        o = _as_iv(o)
        return Interval(*_clean(_down(self.lo + o.lo), _up(self.hi + o.hi)))

    __radd__ = __add__

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __sub__(self, o: Any) -> Interval:
        o = _as_iv(o)
        return Interval(*_clean(_down(self.lo - o.hi), _up(self.hi - o.lo)))

    def __rsub__(self, o: Any) -> Interval:
        return _as_iv(o) - self

    def __mul__(self, o: Any) -> Interval:
        o = _as_iv(o)
        with np.errstate(invalid="ignore"):
            p1, p2 = self.lo * o.lo, self.lo * o.hi
            p3, p4 = self.hi * o.lo, self.hi * o.hi
        # np.minimum/maximum propagate NaN (0 × ∞); _clean turns it into the whole line
        lo = _down(np.minimum(np.minimum(p1, p2), np.minimum(p3, p4)))
        hi = _up(np.maximum(np.maximum(p1, p2), np.maximum(p3, p4)))
        return Interval(*_clean(lo, hi))

    __rmul__ = __mul__

    def reciprocal(self) -> Interval:
        """1/X; the whole line when 0 ∈ X."""
        zero_in = (self.lo <= 0) & (self.hi >= 0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            lo = _down(1.0 / self.hi)
            hi = _up(1.0 / self.lo)
        lo = np.where(zero_in, -_INF, lo)
        hi = np.where(zero_in, _INF, hi)
        return Interval(lo, hi)

    def __truediv__(self, o: Any) -> Interval:
        return self * _as_iv(o).reciprocal()

    def __rtruediv__(self, o: Any) -> Interval:
        return _as_iv(o) * self.reciprocal()

    def abs(self) -> Interval:
        lo = np.where(self.lo >= 0, self.lo, np.where(self.hi <= 0, -self.hi, 0.0))
        hi = np.maximum(np.abs(self.lo), np.abs(self.hi))
        return Interval(lo, hi)

    def sqr(self) -> Interval:
        """X² (tight: never negative)."""
        a = self.abs()
        return Interval(np.maximum(_down(a.lo * a.lo), 0.0), _up(a.hi * a.hi))

    def ipow(self, n: int) -> Interval:
        """Xⁿ for an integer n (repeated outward-rounded products; n < 0 via the reciprocal).

        Parameters
        ----------
        n : int
            The exponent.

        Returns
        -------
        Interval
            An enclosure of Xⁿ.
        """
        if n == 0:
            return Interval.point(np.ones(np.broadcast(self.lo, self.hi).shape))
        if n < 0:
            return self.ipow(-n).reciprocal()
        if n % 2 == 0:
            base = self.sqr()
            out = base
            for _ in range(n // 2 - 1):
                out = _mul_nonneg(out, base)
            return out
        # odd power is monotone: compute lo^n and hi^n with directed products
        return Interval(_pow_directed(self.lo, n, down=True), _pow_directed(self.hi, n, down=False))

    def sqrt(self) -> Interval:
        """√X for X ⊂ [0, ∞) (a lower end below 0 is clipped: callers only take √ of squares sums)."""
        lo = np.maximum(self.lo, 0.0)
        hi = np.maximum(self.hi, 0.0)
        return Interval(np.maximum(_down(np.sqrt(lo)), 0.0), _up(np.sqrt(hi)))

    def intersect(self, o: Interval) -> Interval:
        """X ∩ Y where both are known to contain the same quantity.

        Parameters
        ----------
        o : Interval
            Another enclosure of the same quantity.

        Returns
        -------
        Interval
            X ∩ Y, elementwise (max of the lower ends, min of the upper ends).
        """
        return Interval(np.fmax(self.lo, o.lo), np.fmin(self.hi, o.hi))

    def scale_abs_max(self) -> np.ndarray:
        """max |x| over the interval."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    @property
    def width(self) -> np.ndarray:
        return self.hi - self.lo

    def __getitem__(self, idx: Any) -> Interval:
        return Interval(np.asarray(self.lo)[idx], np.asarray(self.hi)[idx])


def _mul_nonneg(a: Interval, b: Interval) -> Interval:
    return Interval(np.maximum(_down(a.lo * b.lo), 0.0), _up(a.hi * b.hi))


def _pow_directed(x: np.ndarray, n: int, down: bool) -> np.ndarray:
    # x^n for odd n with rounding toward -inf (down) or +inf: |x|^n rounded away/toward 0
    ax = np.abs(x)
    neg = x < 0
    # magnitude rounded up where the result must go away from zero in the requested direction
    mag_up = ax.copy()
    mag_dn = ax.copy()
    for _ in range(n - 1):
        mag_up = _up(mag_up * ax)
        mag_dn = np.maximum(_down(mag_dn * ax), 0.0)
    if down:  # lower bound: positive x -> magnitude down; negative x -> -(magnitude up)
        return np.where(neg, -mag_up, mag_dn)
    return np.where(neg, -mag_dn, mag_up)


def const_interval(value: Any) -> Interval:
    """A rigorous enclosure of a sympy number (a point when it is exactly a float).

    Parameters
    ----------
    value : sympy number
        The constant.

    Returns
    -------
    Interval
        An enclosure of it.
    """
    v = value if isinstance(value, sp.Basic) else _number(value)
    if isinstance(v, sp.Float):
        v = sp.Rational(v)  # the exact binary value the Float holds
    if isinstance(v, (sp.Rational, sp.Integer)):
        fr = Fraction(int(v.p), int(v.q))
        f = np.float64(float(fr))
        if Fraction(float(f)) == fr:
            return Interval.point(f)
        return Interval(np.asarray(_down(f)), np.asarray(_up(f)))
    f = np.float64(float(v))  # π, e, …: float() is within ½ ulp; widen by 2 ulp each side
    return Interval(np.asarray(_down(_down(f))), np.asarray(_up(_up(f))))


def _as_iv(o: Any) -> Interval:
    if isinstance(o, Interval):
        return o
    if isinstance(o, (int, float, np.floating, np.integer)):
        return Interval.point(float(o))
    if isinstance(o, np.ndarray):
        return Interval.point(o)
    raise TypeError(f"cannot combine Interval with {type(o).__name__}")


# ---------------------------------------------------------------------------------------------
# sympy → interval functions
# ---------------------------------------------------------------------------------------------


def _tree_eval(expr: sp.Expr, env: dict[sp.Basic, Any], ops: dict[str, Callable[..., Any]]) -> Any:
    """Evaluate ``expr`` bottom-up with the given operations (shared by both back ends)."""
    if expr in env:
        return env[expr]
    if expr.is_Number or isinstance(expr, sp.NumberSymbol):
        val = ops["const"](expr)
    elif isinstance(expr, sp.Symbol):
        raise ValueError(f"free symbol {expr} has no interval value (expected one of {list(env)})")
    elif isinstance(expr, sp.Add):
        args = [_tree_eval(a, env, ops) for a in expr.args]
        val = args[0]
        for a in args[1:]:
            val = ops["add"](val, a)
    elif isinstance(expr, sp.Mul):
        args = [_tree_eval(a, env, ops) for a in expr.args]
        val = args[0]
        for a in args[1:]:
            val = ops["mul"](val, a)
    elif isinstance(expr, sp.Pow):
        base, ex = expr.args
        b = _tree_eval(base, env, ops)
        if ex.is_Integer:
            val = ops["ipow"](b, int(ex))
        elif ex.is_Rational and ex.q == 2:
            s = ops["sqrt"](b)
            val = ops["ipow"](s, int(ex.p))
        else:
            raise ValueError(f"unsupported power {expr} in interval evaluation (integer or n/2 only)")
    elif isinstance(expr, sp.Abs):
        val = ops["abs"](_tree_eval(expr.args[0], env, ops))
    else:
        raise ValueError(f"unsupported operation {type(expr).__name__} in {expr} for interval evaluation")
    env[expr] = val
    return val


_NUMPY_OPS: dict[str, Callable[..., Any]] = {
    "const": const_interval,
    "add": lambda a, b: a + b,
    "mul": lambda a, b: a * b,
    "ipow": lambda a, n: a.ipow(n),
    "sqrt": lambda a: a.sqrt(),
    "abs": lambda a: a.abs(),
}


def compile_interval(exprs: Sequence[sp.Expr], symbols: Sequence[sp.Symbol]
                     ) -> Callable[..., list[Interval]]:
    """``f(*intervals) -> [enclosure of each expr]`` with numpy :class:`Interval` arithmetic.

    Structurally equal subexpressions are evaluated once (the evaluation memo is keyed by the
    sympy node, which hashes structurally); the enclosure does not depend on that.

    Parameters
    ----------
    exprs : sequence of sympy expressions
        Built from +, ×, integer powers, √ and Abs.
    symbols : sequence of symbols
        The arguments, in order.

    Returns
    -------
    callable
        ``f(*intervals) -> list of Interval``.
    """
    exprs = [_expr(e) for e in exprs]
    repl: list[tuple[sp.Symbol, sp.Expr]] = []
    reduced = exprs
    syms = tuple(symbols)
    for e in exprs:
        extra = e.free_symbols - set(syms)
        if extra:
            raise ValueError(f"expression {e} has symbols {extra} outside {syms}")

    def _evaluate(*args: Interval) -> list[Interval]:
        if len(args) != len(syms):
            raise ValueError(f"expected {len(syms)} interval arguments, got {len(args)}")
        env: dict[sp.Basic, Any] = dict(zip(syms, args, strict=True))
        for s, e in repl:
            env[s] = _tree_eval(e, env, _NUMPY_OPS)
        return [_tree_eval(e, env, _NUMPY_OPS) for e in reduced]

    return _evaluate


def compile_mpmath_iv(exprs: Sequence[sp.Expr], symbols: Sequence[sp.Symbol]
                      ) -> Callable[..., list[Any]]:
    """The same expressions evaluated with ``mpmath.iv`` intervals (independent back end).

    Arguments are ``mpmath.iv.mpf`` intervals; constants are entered exactly as rationals
    (``iv.mpf(p)/q``) so the enclosure is rigorous at the working precision ``iv.prec``.
    No CSE here, on purpose: the tree is walked as sympy stores it.

    Parameters
    ----------
    exprs : sequence of sympy expressions
        The expressions.
    symbols : sequence of symbols
        The arguments, in order.

    Returns
    -------
    callable
        ``f(*mpmath.iv.mpf) -> list of mpmath.iv.mpf``.
    """
    from mpmath import iv

    cache: dict[sp.Expr, Any] = {}

    def _cached_const(v: sp.Expr) -> Any:
        if v in cache:
            return cache[v]
        cache[v] = out = _const(v)
        return out

    def _const(v: sp.Expr) -> Any:
        if isinstance(v, (sp.Integer, sp.Rational)):
            return iv.mpf(int(v.p)) / int(v.q)
        if isinstance(v, sp.Float):
            return iv.mpf(sp.Rational(v).p) / int(sp.Rational(v).q)
        return iv.mpf([str(sp.N(v, 40, rounding=None))]) + iv.mpf([-1e-30, 1e-30])

    def _ipow(a: Any, n: int) -> Any:
        if n == 0:
            return iv.mpf(1)
        if n < 0:
            return 1 / _ipow(a, -n)
        if n % 2 == 0:
            # even power of an interval containing 0 is [0, max²]
            lo, hi = a.a, a.b
            m = max(abs(lo), abs(hi))
            mn = 0 if (lo <= 0 <= hi) else min(abs(lo), abs(hi))
            base = iv.mpf([mn, m])
            out = base
            for _ in range(n - 1):
                out = out * base
            return out
        out = a
        for _ in range(n - 1):
            out = out * a
        return out

    def _ivsqrt(a: Any) -> Any:
        lo = a.a if a.a > 0 else 0
        return iv.sqrt(iv.mpf([lo, a.b]))

    def _ivabs(a: Any) -> Any:
        return abs(a)

    ops = {"const": _cached_const, "add": lambda a, b: a + b, "mul": lambda a, b: a * b,
           "ipow": _ipow, "sqrt": _ivsqrt, "abs": _ivabs}
    exprs = [_expr(e) for e in exprs]
    syms = tuple(symbols)

    def _evaluate(*args: Any) -> list[Any]:
        env: dict[sp.Basic, Any] = dict(zip(syms, args, strict=True))
        return [_tree_eval(e, env, ops) for e in exprs]

    return _evaluate


def centered(f_center: Interval, grads: Sequence[Interval], deltas: Sequence[Interval]) -> Interval:
    """Mean-value (centered) form: F(X) ⊂ F(c) + Σ ∂ᵢF(X)(Xᵢ − cᵢ).

    Parameters
    ----------
    f_center : Interval
        An enclosure of F at the centre c.
    grads : sequence of Interval
        Enclosures of ∂ᵢF over X.
    deltas : sequence of Interval
        Xᵢ − cᵢ.

    Returns
    -------
    Interval
        The centered form.
    """
    out = f_center
    for g, d in zip(grads, deltas, strict=True):
        out = out + g * d
    return out
