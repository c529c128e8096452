"""Claim: the time-optimal benchmark's OCP agrees with an exhaustive bang/singular search."""

from __future__ import annotations

import math

from designkit.claims import ClaimResult, timed_check
from designkit.feedback import brute_force_min_time, time_optimal
from designkit.feedback.time_optimal import control_structure
from designkit.problems import drone

CLAIM_ID = "feedback_time_optimal_structure"
STATEMENT = (
    "Minimum time to the target (0, −r) of (4) with |u| ≤ u_max from the moving-frame image of the paper's "
    "initial state (x, y, θ) = (3, 5, π/4): the direct OCP and an exhaustive search over bang (±u_max) "
    "and singular (u = 0) arcs with ≤ 3 switchings give the same time, and the OCP control is "
    "bang–singular with ≤ 3 switchings (Pontryagin: H is affine in u)."
)
METHOD = (
    "CasADi multiple shooting (60 intervals, RK4, IPOPT) vs grid search + SLSQP polish on exact arc "
    "flows; agreement within 0.2 % (the piecewise-constant grid cannot switch inside an interval)"
)
SECTION = "Conclusion (time-optimal synthesis); feedback benchmark"


def check() -> ClaimResult:
    """Solve both ways and compare."""

    def body() -> tuple[bool, dict, float | None]:
        p = drone(1.0)
        c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
        x0 = (3 * c + 5 * s, -3 * s + 5 * c)  # rotation (3)
        bf = brute_force_min_time(p, x0, n_grid=20, n_fine=250)
        oc = time_optimal(p, x0)
        st = control_structure(oc.u, p.u_max) if oc.ok else {}
        rel = abs(oc.T - bf.T) / bf.T if oc.ok and bf.ok else math.inf
        ok = rel <= 2e-3 and st.get("switchings", 99) <= 3 and st.get("fraction_other", 1.0) <= 0.1
        ev = {"x0": list(x0), "T_ocp": oc.T, "T_brute_force": bf.T, "relative_difference": rel,
              "brute_force_sequence": list(bf.sequence), "brute_force_durations": list(bf.durations),
              "ocp_structure": st, "ocp_status": oc.status}
        return ok, ev, (2e-3 - rel) if ok else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
