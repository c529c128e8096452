"""Section 2.1: the frozen pair (C, A + uB) of (5) loses rank exactly at u = 0."""

from __future__ import annotations

from typing import Any

import sympy as sp

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone

CLAIM_ID = "singular_inputs_exactly_zero"
STATEMENT = (
    "For the drone embedding (5), the frozen pair (C, A + uB) is observable for every real u ≠ 0 "
    "and unobservable at u = 0: the singular input set is exactly {0} (u = 0 is the strong "
    "inobservability value of Section 2.1 and Section 4)."
)
METHOD = (
    "exact sympy arithmetic: symbolic observability matrix O(u) = [C; C(A+uB); C(A+uB)²], gcd of "
    "its maximal minors, real roots (designkit.observability.singular_inputs); cross-checked by "
    "the exact rank of O at u = 0 and at u = 1/7"
)
SECTION = "2.1"


def _body() -> tuple[bool, dict[str, Any], float | None]:
    # lazy: designkit.observability imports python-control (~5 s), kept off the claim listing
    from designkit.observability.singular import U, singular_inputs, symbolic_observability_matrix

    system = drone(1.0).system
    res = singular_inputs(system)
    O = symbolic_observability_matrix(system)
    det = sp.factor(O.det())
    rank0 = O.subs(U, 0).rank()
    rank_other = O.subs(U, sp.Rational(1, 7)).rank()
    ok = (not res.never_observable and res.exact == (0,) and sp.simplify(det / U).is_number
          and rank0 == 2 and rank_other == 3)
    evidence = {
        "observability_matrix": str(O.tolist()),
        "det_O(u)": str(det),
        "gcd_of_maximal_minors": str(res.gcd),
        "singular_set": [str(e) for e in res.exact],
        "rank_at_0": int(rank0),
        "rank_at_1/7": int(rank_other),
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
