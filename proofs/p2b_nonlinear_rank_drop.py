"""Section 2.1: the observability rank condition of (4) holds for u ≠ 0 and fails at u = 0."""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone

CLAIM_ID = "nonlinear_rank_drops_at_u0"
STATEMENT = (
    "For (4) with output ρ² = x̃² + ỹ² and constant u, the codistribution spanned by d(h, L_f h, "
    "L_f² h) has rank 2 at every state when u ≠ 0; at u = 0 it drops to rank 1 exactly on the "
    "line ỹ = 0 (the fixed line of the reflection ỹ → −ỹ). For (1) its rank is 2 < 3 everywhere "
    "(the rotation symmetry: not locally weakly observable)."
)
METHOD = (
    "exact sympy: Jacobian of the iterated Lie derivatives, its maximal minors and their common "
    "real zeros (designkit.observability.nonlinear_rank); cross-checked numerically by the rank "
    "of the Jacobian at sample points"
)
SECTION = "2.1"


def _body() -> tuple[bool, dict[str, Any], float | None]:
    # lazy: designkit.observability imports python-control (~5 s), kept off the claim listing
    from designkit.observability.nonlinear import nonlinear_rank

    prob = drone(1.0)
    red = nonlinear_rank(prob.reduced)
    xt, yt = prob.reduced.states
    u = prob.reduced.input_symbol
    conds = [dict(c) for c in red.drop_conditions]
    exact_ok = conds == [{u: sp.Integer(0), yt: sp.Integer(0)}] and red.drop_inputs == (0,)
    rng = np.random.default_rng(7)
    pts = rng.uniform(-5, 5, size=(20, 2))
    ranks_u_nonzero = [red.rank_at(p, uu) for p in pts for uu in (-1.0, -0.3, 0.2, 1.0)]
    ranks_u0_off = [red.rank_at(p, 0.0) for p in pts]
    rank_u0_on = [red.rank_at((p[0], 0.0), 0.0) for p in pts]
    orig = nonlinear_rank(prob.original)
    numeric_ok = (min(ranks_u_nonzero) == 2 and min(ranks_u0_off) == 2 and max(rank_u0_on) == 1)
    ok = exact_ok and numeric_ok and orig.generic_rank == 2 and not orig.full_rank_somewhere
    evidence = {
        "lie_derivatives": [str(e) for e in red.lie_derivatives],
        "maximal_minors": [str(m) for m in red.maximal_minors],
        "drop_conditions": [{str(k): str(v) for k, v in c.items()} for c in conds],
        "numeric_ranks": {"u≠0": sorted(set(ranks_u_nonzero)), "u=0, ỹ≠0": sorted(set(ranks_u0_off)),
                          "u=0, ỹ=0": sorted(set(rank_u0_on))},
        "original_generic_rank": orig.generic_rank,
    }
    return ok, evidence, float("inf") if ok else None


def check() -> ClaimResult:
    """Run the check of this claim.

    Returns
    -------
    ClaimResult
        PASS/FAIL with the evidence and the margin (see ``STATEMENT`` and ``METHOD``).
    """
    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, _body)
