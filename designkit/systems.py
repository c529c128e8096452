"""State-affine systems and control problems.

A *state-affine system* (bilinear dynamics with linear observation) is, in the paper's notation,

    ż = A z + u (B z + b_u) + b,      s = C z,      u ∈ [u_min, u_max],               (5)

with z ∈ ℝⁿ, s ∈ ℝᵖ and a scalar input u.  The input vector b_u (default 0, the paper's (5))
lets systems with an input entering additively be written, e.g. the double integrator ẍ = u.
A :class:`Problem` bundles such a system with the target equilibrium (z*, u*), the symbolic
models it came from and the coordinates that a feedback law reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from designkit.expressions import as_expression, as_expressions
from designkit.limits import check_limit

__all__ = ["StateAffineSystem", "SymbolicModel", "Problem", "as_matrix"]


def as_matrix(value: Any, name: str, ndim: int) -> np.ndarray:
    """Convert ``value`` to a finite, read-only float array with ``ndim`` dimensions.

    A row or column (1 × k or k × 1) becomes a vector when ``ndim`` is 1; a vector becomes one
    row when ``ndim`` is 2 (so ``C = [1, 0, 0]`` is the 1 × 3 output matrix of (5)).

    Parameters
    ----------
    value : array_like
        The entries.
    name : str
        The argument's name, used in the error message.
    ndim : int
        The required number of dimensions (1 or 2).

    Returns
    -------
    ndarray
        A read-only float array with ``ndim`` dimensions.

    Raises
    ------
    ValueError
        If ``value`` is not numeric, has the wrong number of dimensions, or has NaN/inf entries.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array; got {value!r}") from exc
    if ndim == 1 and arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if ndim == 2 and arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-dimensional; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has non-finite entries (NaN or inf): {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class StateAffineSystem:
    """The bilinear system with linear observation ż = A z + u (B z + b_u) + b, s = C z  (5).

    With b_u = 0 (the default) this is the paper's (5), ż = A z + u B z + b.

    Parameters
    ----------
    A, B : (n, n) arrays
        Drift and input matrices.
    b : (n,) array
        Constant drift term.
    C : (p, n) array
        Output matrix.
    u_min, u_max : float
        Input bounds, u_min < u_max.
    relations : sequence of sympy expressions in ``symbols``
        Polynomial relations that vanish on the invariant image of the embedding
        (for the drone z₁ − z₂² − z₃², the manifold 𝒵 of Section 2.2).
    symbols : sequence of sympy symbols
        Names of the coordinates z₁ … zₙ used in ``relations``.
    name : str
        Human-readable name.
    b_u : (n,) array or None, optional
        The input vector of u (B z + b_u); None means 0, the paper's (5).

    Raises
    ------
    ValueError
        If a matrix or vector has the wrong shape or a non-finite entry, if u_min ≥ u_max, or if
        a relation uses a symbol that is not a coordinate.
    """

    A: np.ndarray
    B: np.ndarray
    b: np.ndarray
    C: np.ndarray
    u_min: float
    u_max: float
    relations: tuple[sp.Expr, ...] = ()
    symbols: tuple[sp.Symbol, ...] = ()
    name: str = "state-affine system"
    b_u: np.ndarray | None = None

    def __post_init__(self) -> None:
        A = as_matrix(self.A, "A", 2)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"A must be square; got shape {A.shape}")
        B = as_matrix(self.B, "B", 2)
        if B.shape != (n, n):
            raise ValueError(f"B must have the shape of A, {(n, n)}; got {B.shape}")
        b = as_matrix(self.b, "b", 1)
        if b.shape != (n,):
            raise ValueError(f"b must have shape ({n},) to match A {A.shape}; got {b.shape}")
        b_u = np.zeros(n) if self.b_u is None else as_matrix(self.b_u, "b_u", 1)
        if b_u.shape != (n,):
            raise ValueError(f"b_u must have shape ({n},) to match A {A.shape}; got {b_u.shape}")
        b_u.setflags(write=False)
        C = as_matrix(self.C, "C", 2)
        if C.shape[1] != n:
            raise ValueError(f"C must have {n} columns to match A {A.shape}; got shape {C.shape}")
        for nm in ("u_min", "u_max"):
            v = getattr(self, nm)
            try:
                fv = float(v)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{nm} must be a real number; got {v!r}") from exc
            if not np.isfinite(fv):
                raise ValueError(f"{nm} must be finite; got {v!r}")
            object.__setattr__(self, nm, fv)
        if not self.u_min < self.u_max:
            raise ValueError(f"u_min must be < u_max; got u_min={self.u_min}, u_max={self.u_max}")
        syms = tuple(self.symbols) or tuple(sp.symbols(f"z1:{n + 1}", real=True))
        if len(syms) != n:
            raise ValueError(f"symbols must name the {n} coordinates; got {len(syms)}")
        if isinstance(self.relations, str | sp.Basic) or not isinstance(self.relations, list | tuple):
            raise ValueError(f"relations must be a sequence of polynomials in the coordinates; got "
                             f"{type(self.relations).__name__}")
        check_limit("max_expression_nodes", len(self.relations), "the number of relations")
        # never sympify: a string is parsed by the whitelist grammar (designkit.expressions)
        rels = tuple(as_expression(r, syms, where=f"relations[{i}]", polynomial=True)
                     for i, r in enumerate(self.relations))
        for nm, val in (("A", A), ("B", B), ("b", b), ("C", C), ("b_u", b_u)):
            object.__setattr__(self, nm, val)
        object.__setattr__(self, "symbols", syms)
        object.__setattr__(self, "relations", rels)

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """State dimension n."""
        return self.A.shape[0]

    @property
    def p(self) -> int:
        """Output dimension p."""
        return self.C.shape[0]

    @property
    def has_input_vector(self) -> bool:
        """Whether the input enters additively too (b_u ≠ 0), beyond the paper's (5)."""
        return bool(np.any(self.b_u != 0.0))

    # -- evaluation ----------------------------------------------------------------------------
    def check_input(self, u: float, name: str = "u") -> float:
        """Return ``u`` as float after checking it is finite and within [u_min, u_max].

        Parameters
        ----------
        u : float
            The input value.
        name : str, optional
            The argument's name, used in the error message.

        Returns
        -------
        float
            ``u`` as a Python float (a relative slack of 1e-12 is allowed at the bounds).

        Raises
        ------
        ValueError
            If ``u`` is not finite or lies outside [u_min, u_max].
        """
        if u is None or isinstance(u, bool | np.bool_ | str | bytes):
            raise ValueError(f"{name} must be a real number; got {type(u).__name__} {str(u)[:40]!r}")
        try:
            uf = float(u)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{name} must be a finite real number; got {type(u).__name__} "
                             f"{str(u)[:40]!r}") from None
        if not np.isfinite(uf):
            raise ValueError(f"{name} must be finite; got {u!r}")
        tol = 1e-12 * max(1.0, abs(self.u_min), abs(self.u_max))
        if uf < self.u_min - tol or uf > self.u_max + tol:
            raise ValueError(f"{name}={uf} is outside the input bounds [{self.u_min}, {self.u_max}]")
        return uf

    def frozen(self, u: float) -> np.ndarray:
        """The frozen-input matrix A + u B of the linear part of (5).

        Parameters
        ----------
        u : float
            The frozen input value.

        Returns
        -------
        ndarray
            The (n, n) matrix A + u B.
        """
        return self.A + float(u) * self.B

    def vector_field(self, z: np.ndarray, u: float | np.ndarray) -> np.ndarray:
        """Evaluate ż = A z + u (B z + b_u) + b of (5), vectorized.

        Parameters
        ----------
        z : (..., n) array_like
            States.
        u : float or array_like
            Inputs, broadcastable to ``z.shape[:-1]``.

        Returns
        -------
        ndarray
            ż, shape (..., n).

        Raises
        ------
        ValueError
            If the last dimension of ``z`` is not n.
        """
        z = np.asarray(z, dtype=float)
        if z.shape[-1] != self.n:
            raise ValueError(f"z must have last dimension {self.n}; got shape {z.shape}")
        u = np.asarray(u, dtype=float)[..., None]
        return z @ self.A.T + u * (z @ self.B.T + self.b_u) + self.b

    def output(self, z: np.ndarray) -> np.ndarray:
        """The output s = C z of (5).

        Parameters
        ----------
        z : (..., n) array_like
            States.

        Returns
        -------
        ndarray
            s, shape (..., p).
        """
        z = np.asarray(z, dtype=float)
        return z @ self.C.T

    def relation_residuals(self, z: np.ndarray) -> np.ndarray:
        """Values g(z) of the invariant relations (for the drone z₁ − z₂² − z₃², i.e. 𝒵).

        Parameters
        ----------
        z : (..., n) array_like
            States.

        Returns
        -------
        ndarray
            Shape (..., number of relations); zero on the invariant manifold.
        """
        z = np.asarray(z, dtype=float)
        if not self.relations:
            return np.zeros(z.shape[:-1] + (0,))
        f = sp.lambdify(self.symbols, list(self.relations), "numpy")
        vals = f(*np.moveaxis(z, -1, 0))
        return np.stack([np.broadcast_to(np.asarray(v, float), z.shape[:-1]) for v in vals], -1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (matrices as nested lists).

        Returns
        -------
        dict
            Keys ``name``, ``A``, ``B``, ``b``, ``C``, ``u_min``, ``u_max``, ``coordinates``,
            ``relations``, and ``b_u`` when it is not zero (so the paper's (5) keeps its keys).
        """
        out: dict[str, Any] = {
            "name": self.name,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "b": self.b.tolist(),
            "C": self.C.tolist(),
            "u_min": self.u_min,
            "u_max": self.u_max,
            "coordinates": [str(s) for s in self.symbols],
            "relations": [str(r) for r in self.relations],
        }
        if self.has_input_vector:
            out["b_u"] = self.b_u.tolist()
        return out

    def __repr__(self) -> str:
        return (
            f"StateAffineSystem(name={self.name!r}, n={self.n}, p={self.p}, "
            f"u∈[{self.u_min:g}, {self.u_max:g}], relations={[str(r) for r in self.relations]})"
        )


@dataclass(frozen=True, eq=False)
class SymbolicModel:
    """A single-input control-affine model ẋ = f₀(x) + u f₁(x), output h(x), in sympy.

    For the drone, model (1) (states (x, y, θ), f₀ = (cos θ, sin θ, 0), f₁ = (0, 0, 1),
    h = x² + y²) and its moving-frame form (4).

    Parameters
    ----------
    states : tuple of sympy.Symbol
        The state x = (x₁, …, x_d).
    drift : sympy.Matrix
        The drift f₀(x), a column of length d.
    control_field : sympy.Matrix
        The control vector field f₁(x), a column of length d.
    output : sympy expression or sympy.Matrix
        The output h(x) (a column for several outputs).
    input_symbol : sympy.Symbol, optional
        The input u (default the real symbol ``u``).
    name : str, optional
        Human-readable name.

    Raises
    ------
    ValueError
        If ``drift`` or ``control_field`` is not a column of the length of ``states``.
    """

    states: tuple[sp.Symbol, ...]
    drift: sp.Matrix
    control_field: sp.Matrix
    output: sp.Expr
    input_symbol: sp.Symbol = field(default_factory=lambda: sp.Symbol("u", real=True))
    name: str = ""

    def __post_init__(self) -> None:
        n = len(self.states)
        states = tuple(self.states)
        if not all(isinstance(s, sp.Symbol) for s in states):
            raise ValueError("states must be sympy Symbols")
        # entries are converted before sp.Matrix sees them (it would sympify a string)
        f0 = sp.Matrix(as_expressions(self.drift, states, where="drift"))
        f1 = sp.Matrix(as_expressions(self.control_field, states, where="control_field"))
        if f0.shape != (n, 1) or f1.shape != (n, 1):
            raise ValueError(
                f"drift and control_field must be column vectors of length {n}; "
                f"got {f0.shape} and {f1.shape}"
            )
        object.__setattr__(self, "drift", f0)
        object.__setattr__(self, "control_field", f1)
        out = self.output
        if isinstance(out, sp.MatrixBase | list | tuple):
            out = sp.ImmutableMatrix(as_expressions(out, states, where="output"))
        else:
            out = as_expression(out, states, where="output")
        object.__setattr__(self, "output", out)
        object.__setattr__(self, "states", tuple(self.states))

    @property
    def vector_field(self) -> sp.Matrix:
        """f₀(x) + u f₁(x)."""
        return self.drift + self.input_symbol * self.control_field


@dataclass(frozen=True, eq=False)
class Problem:
    """A dynamic output stabilization problem for a state-affine system.

    Parameters
    ----------
    name : str
        The problem's name (``"drone"`` for the paper's).
    system : StateAffineSystem
        The embedded system (5).
    z_target : (n,) array
        Target equilibrium z* (for the drone (r², 0, −r); the paper prints (r², −r, 0), which is
        not an equilibrium of (5)).
    u_target : float
        Input at the target (for the drone u_max).
    feedback_indices : tuple of int
        Indices of the coordinates of ẑ that a feedback law reads (for the drone (1, 2): the law is
        u(ẑ₂, ẑ₃), Section 2.2).
    original : SymbolicModel or None
        The original model (for the drone, model (1) in (x, y, θ)).
    reduced : SymbolicModel or None
        The reduced model whose output is embedded (for the drone the moving-frame form (4)).
    coordinates : sympy Matrix or None
        The embedding z(x) in the states of ``reduced``.
    parameters : dict
        Problem parameters (for the drone u_max and r).

    Raises
    ------
    ValueError
        If z* has the wrong shape or is not an equilibrium of (5) at u*
        (A z* + u* (B z* + b_u) + b ≠ 0), if u* is outside the
        input bounds, or if a feedback index is out of range.
    """

    name: str
    system: StateAffineSystem
    z_target: np.ndarray
    u_target: float
    feedback_indices: tuple[int, ...]
    original: SymbolicModel | None = None
    reduced: SymbolicModel | None = None
    coordinates: sp.Matrix | None = None
    parameters: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        zt = as_matrix(self.z_target, "z_target", 1)
        if zt.shape != (self.system.n,):
            raise ValueError(f"z_target must have shape ({self.system.n},); got {zt.shape}")
        object.__setattr__(self, "z_target", zt)
        object.__setattr__(self, "u_target", self.system.check_input(self.u_target, "u_target"))
        idx = tuple(int(i) for i in self.feedback_indices)
        if any(i < 0 or i >= self.system.n for i in idx):
            raise ValueError(f"feedback_indices {idx} out of range for n={self.system.n}")
        object.__setattr__(self, "feedback_indices", idx)
        res = self.system.vector_field(zt, self.u_target)
        if np.max(np.abs(res)) > 1e-9 * max(1.0, float(np.max(np.abs(zt)))):
            raise ValueError(
                f"z_target={zt.tolist()} is not an equilibrium at u_target={self.u_target}: "
                f"A z* + u* (B z* + b_u) + b = {res.tolist()}"
            )

    @property
    def u_max(self) -> float:
        """Upper input bound of the system."""
        return self.system.u_max

    @property
    def r(self) -> float:
        """Minimal turning radius r = 1/u_max (drone); a length scale 1/max|u| for any problem.

        For a problem without the parameter ``r`` this is 1/u_max when u_max > 0 and
        1/max(|u_min|, |u_max|) otherwise (an input range [u_min, 0] has no 1/u_max).
        """
        if "r" in self.parameters:
            return float(self.parameters["r"])
        um = self.system.u_max
        return 1.0 / um if um > 0 else 1.0 / max(abs(self.system.u_min), abs(um))

    @property
    def feedback_target(self) -> np.ndarray:
        """The target point in the coordinates the feedback reads (drone: (0, −r))."""
        return self.z_target[list(self.feedback_indices)]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "name": self.name,
            "system": self.system.to_dict(),
            "z_target": self.z_target.tolist(),
            "u_target": self.u_target,
            "feedback_indices": list(self.feedback_indices),
            "parameters": dict(self.parameters),
        }
