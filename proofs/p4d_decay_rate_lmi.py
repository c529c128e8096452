"""Claim (Sections 2.2, 3): the observer-error decay rate at u = u_max by LMI, and its best α."""

from __future__ import annotations

import numpy as np
import sympy as sp

from designkit.certificates.observer import best_alpha, decay_rate_lmi
from designkit.claims import ClaimResult, timed_check
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.problems import drone

CLAIM_ID = "observer_decay_rate_lmi"
STATEMENT = ("At u = u_max the largest common-P decay rate of ε̇ = (A + u_max B − KC)ε equals −max Re λ "
             "(to 1e-6 relative) for K' = (α, 2, 0); for u_max = 1 it is maximal at α = 3, where the "
             "characteristic polynomial is (s + 1)(s² + 2s + 3): every eigenvalue has real part −1.")
METHOD = ("bisection on the bounded LMI (cvxpy + Clarabel), the rate certified by the returned P "
          "(Cholesky + eigenvalues), compared with numpy eigenvalues; exact sympy factorization at α = 3")
SECTION = "2.2, 3.1"


def check() -> ClaimResult:
    """Run the check of this claim.

    Returns
    -------
    ClaimResult
        PASS/FAIL with the evidence and the margin (see ``STATEMENT`` and ``METHOD``).
    """
    def body() -> tuple[bool, dict, float | None]:
        s = drone(1.0).system
        obs = ConstantGainObserver.paper(s)  # K(α) = (αI + A')C' = (α, 2, 0)'
        ev: dict = {}
        worst = 0.0
        for a in (0.5, 1.0, 2.0, 5.0, 10.0, 30.0):
            c = decay_rate_lmi(s, obs.at(a), [1.0])
            spec = -float(np.max(np.linalg.eigvals(obs.error_matrix(1.0, a)).real))
            rel = abs(c.decay_rate - spec) / spec
            worst = max(worst, rel)
            ev[f"alpha={a:g}"] = {"lmi": c.decay_rate, "spectral": spec, "rel_gap": rel,
                                  "verified": c.verify().verified}
        a_star, r_star = best_alpha(s, 1.0)
        lam = sp.Symbol("s")
        M = sp.Matrix([[-3, 2, 0], [-2, 0, 1], [0, -1, 0]])
        cp = sp.factor((lam * sp.eye(3) - M).det())
        paper_M = np.array(M, dtype=float)
        same = np.allclose(paper_M, obs.error_matrix(1.0, 3.0))
        ok = (worst < 1e-6 and all(v["verified"] for v in ev.values()) and abs(a_star - 3) < 1e-4
              and abs(r_star - 1) < 1e-8 and sp.expand(cp - (lam + 1) * (lam**2 + 2 * lam + 3)) == 0 and same)
        ev.update(alpha_star=a_star, rate_star=r_star, charpoly_alpha3=str(cp), matrix_matches=bool(same))
        return ok, ev, 1e-6 - worst

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
