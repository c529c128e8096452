"""Section 2.1 / Figure 1: the rotation and reflection symmetries give indistinguishable pairs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp

from designkit.claims import ClaimResult, timed_check
from designkit.problems import drone

CLAIM_ID = "figure1_indistinguishable_pairs"
STATEMENT = (
    "Figure 1: x₀ = (3, 5, π/4) and its rotation by 2π/3 give the same output ρ²(t) under every "
    "input (here u = 0.8 sin t); under u ≡ 0 the state and its mirror image across the heading "
    "line (ỹ → −ỹ in (4)) give the same ρ²(t) along two distinct straight trajectories; the "
    "reflection is a symmetry only for u = 0 (under u ≡ 0.5 the two outputs differ)."
)
TOLERANCE = 1e-9
METHOD = (
    "exact sympy check of Dg f_u = f_u∘g and h∘g = h (designkit.observability.symmetry_inputs), "
    f"then DOP853 at rtol = atol = 1e-12 over t ∈ [0, 10]: max |Δρ²| / max ρ² < {TOLERANCE:g} "
    "while the states stay ≥ 1 apart; margin = log10(tolerance / worst relative |Δρ²|)"
)
SECTION = "2.1, Figure 1"


def _body() -> tuple[bool, dict[str, Any], float | None]:
    # lazy: designkit.observability imports python-control (~5 s), kept off the claim listing
    from designkit.observability.pairs import figure1_pairs, frame_reflection_map, simulate_pair

    prob = drone(1.0)
    pairs = figure1_pairs(prob.original, prob.reduced, n_samples=201)
    sym_ok = (pairs[0].symmetry.all_inputs and pairs[0].symmetry.output_invariant
              and all(p.symmetry.inputs == (0,) and p.symmetry.output_invariant for p in pairs[1:]))
    worst = max(p.simulation.relative_output_difference for p in pairs)
    apart = min(p.simulation.min_state_distance for p in pairs)
    red = prob.reduced
    w0 = pairs[2].x0_a
    wb = np.array([float(v) for v in sp.Matrix(frame_reflection_map(red.states)).subs(
        dict(zip(red.states, w0, strict=True)))])
    turning = simulate_pair(red, w0, wb, 0.5, 10.0, n_samples=201)
    ok = sym_ok and worst < TOLERANCE and apart >= 1.0 and turning.max_output_difference > 1e-2
    evidence = {
        "pairs": [p.to_dict() for p in pairs],
        "worst_relative_output_difference": worst,
        "min_state_distance": apart,
        "reflection_under_u=0.5_max_output_difference": turning.max_output_difference,
        "tolerance": TOLERANCE,
    }
    margin = math.inf if worst == 0 else math.log10(TOLERANCE / worst)
    return ok, evidence, margin


def check() -> ClaimResult:
    """Run the check of this claim.

    Returns
    -------
    ClaimResult
        PASS/FAIL with the evidence and the margin (see ``STATEMENT`` and ``METHOD``).
    """
    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, _body)
