"""Claim (Sections 2.2, 3.1, (10)): the paper's observer certificate, as a certificate object."""

from __future__ import annotations

from designkit.certificates.observer import IDENTITY_STATEMENT, claim_observer_identity
from designkit.claims import ClaimResult
from designkit.problems import drone

CLAIM_ID = "observer_identity_10"
STATEMENT = IDENTITY_STATEMENT
METHOD = ("designkit.certificates.paper_observer_certificate: exact sympy ½(M + M') with α > 0 and u "
          "symbolic; verify() recomputes it from A, B, C and compares with −α C'C and with −α e₁₁")
SECTION = "3.1, eq. (10)"


def check() -> ClaimResult:
    """Build the certificate for the drone (u_max = 1) and re-verify it exactly."""
    return claim_observer_identity(drone(1.0).system)
