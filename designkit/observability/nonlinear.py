"""The nonlinear observability rank condition for a model ẋ = f₀(x) + u f₁(x), output h(x).

With the input held at a constant value u (a parameter), the output and its time derivatives are
the iterated Lie derivatives L_f^k h along f = f₀ + u f₁.  Their differentials span the
observability codistribution; the system is locally weakly observable at x (for that u) where

    rank J(x, u) = n,       J = ∂(h, L_f h, …, L_f^N h)/∂x                                (★)

(Hermann–Krener, the paper's [21]).  J(x, u) loses rank exactly on the common zero set of its
maximal (n × n) minors, computed here exactly (sympy) as conditions on (x, u).

For (4) with output x̃² + ỹ²: h = x̃² + ỹ², L_f h = 2x̃, L_f² h = 2(uỹ + 1), so

    J = [[2x̃, 2ỹ], [2, 0], [0, 2u]],   minors −4ỹ, 4ux̃, 4u,

full rank for every state when u ≠ 0, and at u = 0 rank 1 exactly on the line ỹ = 0 (elsewhere
at u = 0 the state is locally, but not globally, distinguishable: the reflection ỹ → −ỹ of
Figure 1).  For (1) the generic rank is 2 < 3 for every input (the rotation symmetry).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from designkit.systems import SymbolicModel

__all__ = ["NonlinearRank", "nonlinear_rank"]


@dataclass(frozen=True, eq=False)
class NonlinearRank:
    """Result of :func:`nonlinear_rank` (the rank condition (★) with u a constant parameter).

    Attributes
    ----------
    states, input_symbol : the sympy symbols x and u
    max_order : int, N in (★)
    lie_derivatives : tuple of sympy expressions, (h, L_f h, …, L_f^N h)
    jacobian : sympy Matrix J(x, u), (N + 1) × n
    n : int
    generic_rank : int
        Rank of J at a generic (x, u) (max over random rational points, exact arithmetic).
    maximal_minors : tuple of sympy expressions (factored); empty when generic_rank < n
    drop_conditions : tuple of dict
        The solutions {symbol: value} of "all maximal minors vanish", i.e. where the rank drops
        (for (4): ({u: 0, ỹ: 0},)).  When generic_rank < n the rank is below n everywhere.
    drop_inputs : tuple of sympy numbers
        The constant inputs u at which the rank drops at some state (for (4): (0,)).
    drops_for_every_input : bool
        The rank drops at some state for every u (a drop condition not fixing u, or generic
        rank < n).
    solved : bool
        False when sympy could not solve the minor equations; then only the minors are exact.
    rank_at_drop_inputs : tuple of int
        For each u* in ``drop_inputs``, the generic rank of J(·, u*) over the states (for (4) at
        u = 0 it is still 2: the drop is confined to ỹ = 0).
    """

    states: tuple[sp.Symbol, ...]
    input_symbol: sp.Symbol
    max_order: int
    lie_derivatives: tuple[sp.Expr, ...]
    jacobian: sp.Matrix
    n: int
    generic_rank: int
    maximal_minors: tuple[sp.Expr, ...]
    drop_conditions: tuple[dict[sp.Symbol, sp.Expr], ...]
    drop_inputs: tuple[sp.Expr, ...]
    drops_for_every_input: bool
    solved: bool
    rank_at_drop_inputs: tuple[int, ...] = ()

    @property
    def full_rank_somewhere(self) -> bool:
        """Some (x, u) satisfies (★); False means the model is nowhere locally weakly observable."""
        return self.generic_rank == self.n

    def rank_at(self, x: Any, u: float) -> int:
        """Numerical rank of J(x, u) at a state x and a constant input u.

        Parameters
        ----------
        x : array_like
            The state, n entries.
        u : float
            The constant input.

        Returns
        -------
        int
            ``numpy.linalg.matrix_rank`` of J(x, u).

        Raises
        ------
        ValueError
            If ``x`` does not have n entries.
        """
        xv = np.asarray(x, dtype=float).reshape(-1)
        if xv.shape != (self.n,):
            raise ValueError(f"x must have {self.n} entries; got shape {np.shape(x)}")
        f = sp.lambdify((*self.states, self.input_symbol), self.jacobian, "numpy")
        Jv = np.array(f(*xv, float(u)), dtype=float)
        return int(np.linalg.matrix_rank(Jv))

    def describe(self) -> str:
        """One line: where the rank condition (★) fails."""
        if not self.full_rank_somewhere:
            return f"rank {self.generic_rank} < n = {self.n} everywhere: never locally observable"
        if not self.drop_conditions:
            return f"full rank {self.n} at every state and every constant input"
        conds = "; ".join(
            " and ".join(f"{k} = {v}" for k, v in sorted(c.items(), key=lambda kv: str(kv[0])))
            for c in self.drop_conditions
        )
        return f"full rank {self.n} except where {conds}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (exact expressions as strings) with a one-line ``summary``."""
        return {
            "states": [str(s) for s in self.states],
            "input": str(self.input_symbol),
            "max_order": self.max_order,
            "lie_derivatives": [str(e) for e in self.lie_derivatives],
            "n": self.n,
            "generic_rank": self.generic_rank,
            "full_rank_somewhere": self.full_rank_somewhere,
            "maximal_minors": [str(m) for m in self.maximal_minors],
            "drop_conditions": [
                {str(k): str(v) for k, v in c.items()} for c in self.drop_conditions
            ],
            "drop_inputs": [float(v) for v in self.drop_inputs],
            "drop_inputs_exact": [str(v) for v in self.drop_inputs],
            "drops_for_every_input": self.drops_for_every_input,
            "solved": self.solved,
            "rank_at_drop_inputs": {str(float(v)): r for v, r in zip(self.drop_inputs,
                                                                   self.rank_at_drop_inputs,
                                                                   strict=True)},
            "summary": self.describe(),
        }


def _lie_derivative(phi: sp.Expr, field: sp.Matrix, states: tuple[sp.Symbol, ...]) -> sp.Expr:
    """L_f φ = ∇φ · f."""
    return sp.expand(sum(sp.diff(phi, s) * field[i] for i, s in enumerate(states)))


def _generic_rank(J: sp.Matrix, symbols: tuple[sp.Symbol, ...], trials: int = 4) -> int:
    """max rank of J over a few pseudo-random rational points (exact; = generic rank w.p. 1)."""
    rng = np.random.default_rng(12345)
    best = 0
    for _ in range(trials):
        vals = {s: sp.Rational(int(rng.integers(-97, 98)), int(rng.integers(1, 23))) for s in symbols}
        Jv = J.xreplace(vals)
        if any(e.has(sp.sin, sp.cos, sp.exp, sp.tan) for e in Jv):
            Jv = Jv.evalf(50)
            sv = np.linalg.svd(np.array(Jv.tolist(), dtype=float), compute_uv=False)
            r = int(np.sum(sv > 1e-10 * max(1.0, sv[0]))) if sv.size else 0
        else:
            r = int(Jv.rank())
        best = max(best, r)
    return best


def nonlinear_rank(model: SymbolicModel, *, max_order: int | None = None) -> NonlinearRank:
    """Evaluate the observability rank condition (★) of ``model`` with u a constant parameter.

    Parameters
    ----------
    model : SymbolicModel
        ẋ = f₀(x) + u f₁(x), output h(x) (polynomial or trigonometric).
    max_order : int, optional
        N, the highest Lie derivative used; default n (the state dimension).  Adding more
        derivatives can only raise the rank; for a model embedded in an n_z-dimensional
        state-affine system (5), N = n_z − 1 already gives the whole codistribution
        (Cayley–Hamilton on A + uB), which for (4) is N = 2 = n.

    Returns
    -------
    NonlinearRank
        The Lie derivatives, J(x, u), its generic rank and where the rank drops.

    Raises
    ------
    ValueError
        If ``model`` is not a SymbolicModel or ``max_order`` is not a non-negative integer.
    """
    if not isinstance(model, SymbolicModel):
        raise ValueError(f"model must be a SymbolicModel; got {type(model).__name__}")
    states = tuple(model.states)
    n = len(states)
    N = n if max_order is None else max_order
    if int(N) != N or int(N) < 0:
        raise ValueError(f"max_order must be a non-negative integer; got max_order={max_order!r}")
    N = int(N)
    u = model.input_symbol
    f = model.vector_field
    lies = [sp.expand(model.output)]
    for _ in range(N):
        lies.append(sp.expand(sp.trigsimp(_lie_derivative(lies[-1], f, states))))
    J = sp.Matrix([[sp.diff(L, s) for s in states] for L in lies])
    grank = _generic_rank(J, (*states, u))

    minors: list[sp.Expr] = []
    conditions: list[dict[sp.Symbol, sp.Expr]] = []
    drop_inputs: list[sp.Expr] = []
    solved = True
    every = grank < n
    if grank == n:
        for rows in itertools.combinations(range(J.rows), n):
            m = sp.factor(sp.trigsimp(sp.expand(J.extract(list(rows), list(range(n))).det())))
            if m != 0:
                minors.append(m)
        try:
            sols = sp.solve(minors, [*states, u], dict=True)
        except (NotImplementedError, ValueError, TypeError):
            sols, solved = [], False
        if solved:
            seen: set[str] = set()
            for s in sols:
                cond = {k: sp.simplify(v) for k, v in s.items()}
                key = str(sorted((str(k), str(v)) for k, v in cond.items()))
                if key in seen:
                    continue
                seen.add(key)
                if any(not v.is_real and v.is_real is not None for v in cond.values()):
                    continue  # complex-only solution: no real state drops rank there
                conditions.append(cond)
                if u in cond and not cond[u].free_symbols:
                    drop_inputs.append(cond[u])
                else:
                    every = True
    # a solution family that adds equations to another one is contained in it: keep the larger
    conditions = [c for c in conditions
                  if not any(o is not c and set(o.items()) < set(c.items()) for o in conditions)]
    drop_set = sorted(set(drop_inputs), key=lambda e: float(e))
    rank_at_drops = tuple(_generic_rank(J.xreplace({u: v}), states) for v in drop_set)
    return NonlinearRank(
        states=states,
        input_symbol=u,
        max_order=N,
        lie_derivatives=tuple(lies),
        jacobian=J,
        n=n,
        generic_rank=grank,
        maximal_minors=tuple(minors),
        drop_conditions=tuple(conditions),
        drop_inputs=tuple(drop_set),
        drops_for_every_input=every,
        solved=solved,
        rank_at_drop_inputs=rank_at_drops,
    )
