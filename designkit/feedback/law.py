"""``FeedbackLaw``: one stabilizing feedback u(x̃, ỹ) for the feedback system (9), several views.

A feedback law for (9) (equivalently for (4)) is a map u : ℝ² → [u_min, u_max] (u_min = −u_max
for the drone's laws, the default).  In the coupled
loop (7) it is evaluated at the observer coordinates, u(ẑ) = u(ẑ₂, ẑ₃).  Every law offers

* a vectorized numpy view ``law(xt, yt)`` (arrays of any shape, broadcast),
* a CasADi view ``law.casadi(xt, yt)`` (SX/MX expression, NaN-free with its first and second
  derivatives everywhere),
* a sympy view ``law.sympy(xt, yt)`` where the law has a closed form (``None`` otherwise),
* a compiled-kernel description (``kernel_source``/``kernel_params``) the simulator compiles
  with numba: Python source of ``def law_u(xt, yt, p)`` using only ``math`` and arithmetic on
  floats, where ``p`` is a float64 array equal to ``kernel_params``,

plus ``u_min``, ``u_max``, its smoothness class C^k (``math.inf`` for C^∞), its parameters and a JSON
round-trip (``to_dict``/``from_dict``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

import designkit.limits as _limits

__all__ = ["FeedbackLaw", "LawCheck", "register_law_kind", "law_from_dict", "save_law", "load_law"]

_FACTORIES: dict[str, Callable[..., FeedbackLaw]] = {}


def register_law_kind(kind: str) -> Callable[[Callable[..., FeedbackLaw]], Callable[..., FeedbackLaw]]:
    """Decorator registering a factory ``f(u_max=..., **params) -> FeedbackLaw`` for ``kind``.

    ``FeedbackLaw.from_dict`` rebuilds a law by calling the factory of its ``kind`` with the
    stored parameters.

    Parameters
    ----------
    kind : str
        The family name stored in ``to_dict()["kind"]``.

    Returns
    -------
    callable
        The decorator.
    """

    def deco(f: Callable[..., FeedbackLaw]) -> Callable[..., FeedbackLaw]:
        """Register ``f`` (the factory) under ``kind`` and return it unchanged."""
        _FACTORIES[kind] = f
        return f

    return deco


@dataclass(frozen=True)
class LawCheck:
    """Outcome of :meth:`FeedbackLaw.check`: ``ok`` and the evidence behind it."""

    ok: bool
    max_abs_u: float
    u_at_target: float
    n_points: int
    messages: tuple[str, ...] = ()
    min_u: float | None = None
    max_u: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``min_u``/``max_u`` only when the check recorded them)."""
        out: dict[str, Any] = {
            "ok": self.ok,
            "max_abs_u": self.max_abs_u,
            "u_at_target": self.u_at_target,
            "n_points": self.n_points,
            "messages": list(self.messages),
        }
        if self.min_u is not None:
            out["min_u"] = self.min_u
            out["max_u"] = self.max_u
        return out


@dataclass(frozen=True, eq=False)
class FeedbackLaw:
    """A bounded feedback u(x̃, ỹ) ∈ [u_min, u_max] for (9), stabilizing ``target`` ((0, −r) for the drone).

    Parameters
    ----------
    name : str
        Display name.
    kind : str
        Registered family name (``"maillot"``, ``"smooth_step"``, ``"synthesized"``, …);
        ``from_dict`` uses it to rebuild the law.
    u_max : float
        The upper input bound; the law must satisfy u ≤ u_max.
    target : (float, float)
        The point (x̃, ỹ) the law stabilizes, (0, −1/u_max) for the drone.
    params : dict
        The family parameters (JSON numbers or lists of numbers).
    smoothness : int or math.inf
        Regularity class C^k of u.
    numpy_fn : callable (xt, yt) -> u
    casadi_fn : callable (xt, yt) -> casadi expression, or None
    sympy_fn : callable (xt, yt) -> sympy expression, or None
    kernel_source : str or None
        Source of ``def law_u(xt, yt, p)`` for the compiled simulator path.
    kernel_params : tuple of float
        The array ``p`` passed to ``law_u``.
    interval_fn : callable (xlo, xhi, ylo, yhi) -> (ulo, uhi), or None
        A rigorous enclosure of u over boxes [xlo, xhi] × [ylo, yhi] (numpy arrays of boxes,
        vectorized, outward rounded), used by the cell-based certificates.
    certificate : dict or None
        A stored GAS certificate (e.g. from synthesis), JSON-ready.
    u_min : float or None
        The lower input bound, u ≥ u_min (None means −u_max, every drone law); u_min < u_max.
    u_target : float or None
        The value λ(target) = u* the law takes at its target (None means u_max, the drone's).
    jacobian_interval_fn : callable (xlo, xhi, ylo, yhi) -> ((gxlo, gxhi), (gylo, gyhi)), or None
        A rigorous enclosure of the gradient ∇u = (∂u/∂x̃, ∂u/∂ỹ) over boxes (vectorized,
        outward rounded), used by the region-of-attraction certificate's mean-value form.
    """

    name: str
    kind: str
    u_max: float
    target: tuple[float, float]
    params: dict[str, Any]
    smoothness: float
    numpy_fn: Callable[[np.ndarray, np.ndarray], np.ndarray]
    casadi_fn: Callable[[Any, Any], Any] | None = None
    sympy_fn: Callable[[sp.Expr, sp.Expr], sp.Expr] | None = None
    kernel_source: str | None = None
    kernel_params: tuple[float, ...] = ()
    interval_fn: Callable[..., tuple[np.ndarray, np.ndarray]] | None = None
    certificate: dict[str, Any] | None = field(default=None)
    u_min: float | None = None
    u_target: float | None = None
    jacobian_interval_fn: Callable[..., tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]] \
        | None = None

    def __post_init__(self) -> None:
        um = float(self.u_max)
        if not math.isfinite(um) or (um <= 0 and self.u_min is None):
            raise ValueError(f"u_max must be a positive finite number (any finite number above u_min when "
                             f"u_min is given); got {self.u_max!r}")
        object.__setattr__(self, "u_max", um)
        lo = -um if self.u_min is None else float(self.u_min)
        if not (math.isfinite(lo) and lo < um):
            raise ValueError(f"u_min must be a finite number below u_max = {um:g}; got {self.u_min!r}")
        object.__setattr__(self, "u_min", lo)
        ut = um if self.u_target is None else float(self.u_target)
        if not (math.isfinite(ut) and lo <= ut <= um):
            raise ValueError(f"u_target must lie in [u_min, u_max] = [{lo:g}, {um:g}]; got {self.u_target!r}")
        object.__setattr__(self, "u_target", ut)
        t = tuple(float(v) for v in self.target)
        if len(t) != 2 or not all(math.isfinite(v) for v in t):
            raise ValueError(f"target must be two finite numbers (x̃, ỹ); got {self.target!r}")
        object.__setattr__(self, "target", t)
        object.__setattr__(self, "kernel_params", tuple(float(v) for v in self.kernel_params))

    # -- views ---------------------------------------------------------------------------------
    def __call__(self, xt: Any, yt: Any) -> np.ndarray:
        """u(x̃, ỹ), vectorized; arrays broadcast."""
        xt_a = np.asarray(xt, dtype=float)
        yt_a = np.asarray(yt, dtype=float)
        return np.asarray(self.numpy_fn(xt_a, yt_a), dtype=float)

    def casadi(self, xt: Any, yt: Any) -> Any:
        """CasADi expression of u(x̃, ỹ) (SX or MX, as the arguments).

        Parameters
        ----------
        xt, yt : casadi.SX or casadi.MX
            x̃, ỹ.

        Returns
        -------
        casadi expression

        Raises
        ------
        NotImplementedError
            If the law has no CasADi view.
        """
        if self.casadi_fn is None:
            raise NotImplementedError(f"law {self.name!r} has no CasADi view")
        return self.casadi_fn(xt, yt)

    def sympy(self, xt: sp.Expr | None = None, yt: sp.Expr | None = None) -> sp.Expr | None:
        """Sympy expression of u(x̃, ỹ), or None when the law has no closed form.

        Parameters
        ----------
        xt, yt : sympy.Expr or None
            x̃, ỹ (default: the symbols ``xt``, ``yt``).

        Returns
        -------
        sympy.Expr or None
        """
        if self.sympy_fn is None:
            return None
        xt = sp.Symbol("xt", real=True) if xt is None else xt
        yt = sp.Symbol("yt", real=True) if yt is None else yt
        return self.sympy_fn(xt, yt)

    def interval(self, xlo: Any, xhi: Any, ylo: Any, yhi: Any) -> tuple[np.ndarray, np.ndarray]:
        """Rigorous enclosure [ulo, uhi] ⊇ u([xlo, xhi] × [ylo, yhi]) (vectorized over boxes)."""
        if self.interval_fn is None:
            raise NotImplementedError(f"law {self.name!r} has no interval enclosure")
        args = [np.asarray(v, dtype=float) for v in (xlo, xhi, ylo, yhi)]
        if np.any(args[0] > args[1]) or np.any(args[2] > args[3]):
            raise ValueError("interval boxes need xlo <= xhi and ylo <= yhi")
        return self.interval_fn(*args)

    def jacobian_interval(self, xlo: Any, xhi: Any, ylo: Any, yhi: Any
                          ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """Rigorous enclosure of ∇u = (∂u/∂x̃, ∂u/∂ỹ) over boxes [xlo, xhi] × [ylo, yhi].

        Parameters
        ----------
        xlo, xhi, ylo, yhi : array_like
            The boxes (broadcast), xlo ≤ xhi and ylo ≤ yhi.

        Returns
        -------
        ((ndarray, ndarray), (ndarray, ndarray))
            ([∂ₓu lower, upper], [∂ᵧu lower, upper]).

        Raises
        ------
        NotImplementedError
            If the law has no gradient enclosure.
        ValueError
            If a box has a lower end above its upper end.
        """
        if self.jacobian_interval_fn is None:
            raise NotImplementedError(f"law {self.name!r} has no gradient enclosure")
        args = [np.asarray(v, dtype=float) for v in (xlo, xhi, ylo, yhi)]
        if np.any(args[0] > args[1]) or np.any(args[2] > args[3]):
            raise ValueError("interval boxes need xlo <= xhi and ylo <= yhi")
        return self.jacobian_interval_fn(*args)

    @property
    def r(self) -> float:
        """Radius of the target circle, r = 1/u_max (∞ when u_max ≤ 0: no circle)."""
        return 1.0 / self.u_max if self.u_max > 0 else math.inf

    @property
    def length_scale(self) -> float:
        """The law's length scale: its ``scale`` parameter where it has one, else r = 1/u_max."""
        sc = self.params.get("scale")
        return float(sc) if isinstance(sc, int | float) and not isinstance(sc, bool) and sc > 0 else self.r

    # -- checks --------------------------------------------------------------------------------
    def check(self, half_width: float | None = None, n_grid: int = 201, n_random: int = 2000,
              seed: int = 0) -> LawCheck:
        """Check u_min ≤ u ≤ u_max on a dense grid and at random points, u(target) = u*, finiteness.

        The grid covers [−L, L]² around the target with L = ``half_width`` (default 10 times the
        law's length scale, 10 r for the drone's laws) and includes the lines x̄ = 0 and ỹ = −r
        where piecewise laws switch.  u* is ``u_target`` (u_max for the drone's laws).

        Parameters
        ----------
        half_width : float or None
            L (default 10 ``length_scale``).
        n_grid : int
            Grid points per axis.
        n_random : int
            Random points.
        seed : int
            Seed of the random points.

        Returns
        -------
        LawCheck
        """
        L = 10.0 * self.length_scale if half_width is None else float(half_width)
        x0, y0 = self.target
        g = np.linspace(-L, L, n_grid)
        g = np.union1d(g, [0.0])
        X, Y = np.meshgrid(x0 + g, y0 + g)
        rng = np.random.default_rng(seed)
        R = rng.uniform(-L, L, size=(2, n_random))
        xs = np.concatenate([X.ravel(), x0 + R[0]])
        ys = np.concatenate([Y.ravel(), y0 + R[1]])
        u = self(xs, ys)
        msgs: list[str] = []
        ok = True
        if u.shape != xs.shape:
            ok = False
            msgs.append(f"numpy view returned shape {u.shape} for inputs of shape {xs.shape}")
        finite = np.all(np.isfinite(u))
        if not finite:
            ok = False
            msgs.append(f"{int(np.sum(~np.isfinite(u)))} non-finite values of u")
        max_abs = float(np.nanmax(np.abs(u))) if u.size else 0.0
        u_hi = float(np.nanmax(u)) if u.size else 0.0
        u_lo = float(np.nanmin(u)) if u.size else 0.0
        tol = 1e-12 * max(self.u_max, abs(self.u_min))
        symmetric = self.u_min == -self.u_max
        if symmetric and max_abs > self.u_max + tol:
            ok = False
            msgs.append(f"|u| reaches {max_abs:.6g} > u_max = {self.u_max:g}")
        elif not symmetric and (u_hi > self.u_max + tol or u_lo < self.u_min - tol):
            ok = False
            msgs.append(f"u ranges over [{u_lo:.6g}, {u_hi:.6g}], not inside [u_min, u_max] = "
                        f"[{self.u_min:g}, {self.u_max:g}]")
        ut = float(self(x0, y0))
        us = float(self.u_target)
        if not abs(ut - us) <= 1e-9 * max(self.u_max, abs(self.u_min)):
            ok = False
            name = "u_max" if us == self.u_max else "u*"
            msgs.append(f"u(target) = {ut:.12g} differs from {name} = {us:g}")
        if self.casadi_fn is not None and finite:
            s_ok, s_msg = self.check_smoothness()
            ok = ok and s_ok
            if not s_ok:
                msgs.append(s_msg)
        return LawCheck(ok=ok, max_abs_u=max_abs, u_at_target=ut, n_points=int(xs.size),
                        messages=tuple(msgs), min_u=None if symmetric else u_lo,
                        max_u=None if symmetric else u_hi)

    def switching_lines(self) -> tuple[float, ...]:
        """Values of x̄ where the formula switches branches: x̄ = 0, and x̄ = −ε for the paper's law."""
        lines = [0.0]
        if "eps" in self.params:
            lines.append(-float(self.params["eps"]))
        return tuple(lines)

    def check_smoothness(self, h: float | None = None, n_y: int = 9) -> tuple[bool, str]:
        """Regularity consistent with the declared class C^k on the switching lines.

        With the CasADi view, for every derivative of order j ≤ min(k, 2), the difference
        δ(h) = |D^j u(ℓ + h) − D^j u(ℓ − h)| / (1 + |D^j u|) across each switching line x̄ = ℓ, at n_y
        values of ȳ in [−5L, 5L] (L the ``length_scale``, r for the drone's laws), must either be
        small (≤ 1e−3) or shrink with h: a jump of D^j u keeps δ(h/100) ≈ δ(h) = O(1), continuity
        gives δ(h/100) ≈ δ(h)/100.  h = 1e−6 L by default;
        all derivatives must be finite.  Returns (ok, message).
        """
        import casadi as ca

        kmax = 2 if math.isinf(self.smoothness) else min(int(self.smoothness), 2)
        h = 1e-6 * self.length_scale if h is None else float(h)
        z = ca.SX.sym("z", 2)
        u = self.casadi(z[0], z[1])
        outs = [u, ca.gradient(u, z), ca.hessian(u, z)[0]][: kmax + 1]
        F = ca.Function("D", [z], outs)
        x0, y0 = self.target

        def jumps(x: float, yy: float, step: float) -> list[tuple[float, float]]:
            """(raw jump, relative jump) of each derivative order across x̄ = x at ỹ = yy, from
            the derivatives at x̄ = x ± ``step``."""
            left = F(ca.DM([x - step, yy]))
            right = F(ca.DM([x + step, yy]))
            left = left if isinstance(left, (list, tuple)) else [left]
            right = right if isinstance(right, (list, tuple)) else [right]
            out = []
            for a, b in zip(left, right, strict=True):
                a, b = np.array(a, float), np.array(b, float)
                if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
                    return [(math.inf, math.inf)] * len(left)
                d = np.abs(a - b)
                out.append((float(np.max(d)),
                            float(np.max(d / (1 + np.maximum(np.abs(a), np.abs(b)))))))
            return out

        worst = 0.0
        for line in self.switching_lines():
            for yy in y0 + np.linspace(-5 * self.length_scale, 5 * self.length_scale, n_y):
                big = jumps(x0 + line, yy, h)
                if any(math.isinf(v[0]) for v in big):
                    return False, f"non-finite derivative next to x̄ = {line:g}, ỹ = {yy:g}"
                small = jumps(x0 + line, yy, h / 100) if max(v[1] for v in big) > 1e-3 else big
                for j, ((db, rb), (ds, _rs)) in enumerate(zip(big, small, strict=True)):
                    # continuity: the jump shrinks like h; a true jump stays the same size
                    if rb > 1e-3 and ds > 0.5 * db:
                        return False, (f"derivative of order {j} jumps across x̄ = {line:g} at ỹ = {yy:g} "
                                       f"(jump {ds:.3g} at h/100, {db:.3g} at h), inconsistent with "
                                       f"C^{self.smoothness}")
                    worst = max(worst, rb if ds <= 0.5 * db else 0.0)
        return True, (f"derivatives of order ≤ {kmax} continuous across x̄ ∈ {self.switching_lines()} "
                      f"(max relative jump {worst:.1e})")

    # -- serialization -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description; ``FeedbackLaw.from_dict`` rebuilds the law from it.

        ``u_min`` is written only when it differs from −u_max (so the drone's laws keep their JSON).
        """
        out: dict[str, Any] = {
            "name": self.name,
            "kind": self.kind,
            "u_max": self.u_max,
            "params": _jsonable(self.params),
            "smoothness": "inf" if math.isinf(self.smoothness) else int(self.smoothness),
            "certificate": self.certificate,
        }
        if self.u_min != -self.u_max:
            out = {"name": out.pop("name"), "kind": out.pop("kind"), "u_min": self.u_min} | out
        return out

    @staticmethod
    def from_dict(data: dict[str, Any]) -> FeedbackLaw:
        """Rebuild a law saved by :meth:`to_dict`.

        Parameters
        ----------
        data : dict
            A law description (see :func:`law_from_dict`).

        Returns
        -------
        FeedbackLaw
        """
        return law_from_dict(data)

    def __repr__(self) -> str:
        k = "∞" if math.isinf(self.smoothness) else str(int(self.smoothness))
        lo = "" if self.u_min == -self.u_max else f"u_min={self.u_min:g}, "
        return (f"FeedbackLaw({self.name!r}, kind={self.kind!r}, {lo}u_max={self.u_max:g}, C^{k}, "
                f"{self.params})")


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


_METADATA_PARAMS = {"trained_on"}
"""Parameters that record provenance and are stored, never computed with (any JSON-ready value)."""


def _check_param(kind: str, key: Any, value: Any) -> None:
    """A law parameter from a file: a finite number or a flat list of at most 64 of them."""
    lim = _limits.LIMITS

    def number(v: Any) -> bool:
        if isinstance(v, bool) or not isinstance(v, int | float):
            return False
        if isinstance(v, int):
            return v == 0 or math.log10(abs(v)) < lim.max_integer_digits
        return math.isfinite(v) and abs(v) < 10.0 ** lim.max_integer_digits

    if not isinstance(key, str) or not key.isidentifier() or key.startswith("_"):
        raise ValueError(f"law kind {kind!r}: parameter name {str(key)[:40]!r} is not a plain identifier")
    if key in _METADATA_PARAMS:
        return
    if number(value):
        return
    if isinstance(value, list) and 0 < len(value) <= 64 and all(number(v) for v in value):
        return
    raise ValueError(f"law kind {kind!r}: parameter {key!r} must be a finite number or a list of at most 64 "
                     f"finite numbers; got {type(value).__name__} {str(value)[:40]!r}")


def law_from_dict(data: dict[str, Any]) -> FeedbackLaw:
    """Rebuild a :class:`FeedbackLaw` from ``to_dict`` output; clear errors on bad data.

    The description is data from a file: ``kind`` must be a registered family, ``u_max`` a positive
    finite number, every parameter a finite number or a list of numbers (``trained_on`` is stored
    provenance).  A stored ``certificate`` is **not** believed: the law comes back with
    ``certificate=None``, and whoever needs the GAS certificate re-derives it for its problem with
    :func:`designkit.feedback.gas.half_plane_gas_certificate` (a file's ``{"ok": true}`` proves
    nothing).

    Parameters
    ----------
    data : dict
        A law description: ``kind`` (a registered family), ``u_max``, ``params`` and optionally
        ``u_min`` (default −u_max; passed to the factory only when it differs, so a family
        without a lower bound of its own refuses it), ``name``, ``smoothness``, ``certificate``
        (ignored, see above).

    Returns
    -------
    FeedbackLaw

    Raises
    ------
    ValueError
        If a key is missing, the kind is unknown, or the parameters do not fit the family.
    """
    if not isinstance(data, dict):
        raise ValueError(f"a law description must be a JSON object; got {type(data).__name__}")
    for key in ("kind", "u_max", "params"):
        if key not in data:
            present = sorted(map(str, data))[:10]
            raise ValueError(f"law description lacks the key {key!r}; keys present: {present}")
    # the built-in families (feedback/laws.py, feedback/structured.py) registered themselves when
    # the package was imported: designkit/feedback/__init__.py imports them (tested in a fresh process)
    kind = data["kind"]
    if not isinstance(kind, str) or kind not in _FACTORIES:
        raise ValueError(f"unknown law kind {str(kind)[:40]!r}; known kinds: {sorted(_FACTORIES)}")
    u_max = data["u_max"]
    lower = 0 if "u_min" not in data else -1e12  # with u_min given, u_max need not be positive
    if isinstance(u_max, bool) or not isinstance(u_max, int | float) or not (
            math.isfinite(float(u_max)) and lower < float(u_max) < 1e12):
        raise ValueError(f"law 'u_max' must be a {'positive ' if lower == 0 else ''}finite number; "
                         f"got {str(u_max)[:40]!r}")
    params = data["params"]
    if not isinstance(params, dict):
        raise ValueError(f"law 'params' must be an object; got {str(params)[:40]!r}")
    for key, value in params.items():
        _check_param(kind, key, value)
    extra: dict[str, float] = {}
    if "u_min" in data:
        u_min = data["u_min"]
        if isinstance(u_min, bool) or not isinstance(u_min, int | float) or not (
                math.isfinite(float(u_min)) and -1e12 < float(u_min) < float(u_max)):
            raise ValueError(f"law 'u_min' must be a finite number below u_max = {float(u_max):g}; "
                             f"got {str(u_min)[:40]!r}")
        if float(u_min) != -float(u_max):
            extra["u_min"] = float(u_min)
    try:
        law = _FACTORIES[kind](u_max=float(u_max), **extra, **params)
    except (TypeError, ArithmeticError) as exc:
        raise ValueError(f"bad parameters for law kind {kind!r}: {str(exc)[:200]}") from None
    return law


def save_law(law: FeedbackLaw, path: Any) -> None:
    """Write ``law.to_dict()`` as JSON to ``path`` (the format ``load_law`` and the CLI read).

    Parameters
    ----------
    law : FeedbackLaw
        The law.
    path : str or path-like
        The file to write.
    """
    Path(path).write_text(json.dumps(law.to_dict(), indent=2, default=str) + "\n", encoding="utf-8")


def load_law(path: Any) -> FeedbackLaw:
    """Read a law saved by :func:`save_law` (data only: the file is parsed as JSON, never executed).

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    FeedbackLaw

    Raises
    ------
    FileNotFoundError
        If ``path`` is not a file.
    ValueError
        Naming the file, when it is not valid JSON or not a law description.
    """
    p = Path(path)
    data = _limits.parse_json(_limits.read_user_text(p, "law file"), f"law file {str(p)[:200]!r}")
    try:
        return law_from_dict(data)
    except ValueError as exc:
        raise ValueError(f"law file {str(p)[:200]!r}: {exc}") from None
