"""Certificates: observer-error LMIs, local stability, Lyapunov/SOS and cell bounds, Theorem 2's α₀.

Every certificate carries the data that proves it, ``verify() -> Verdict`` that re-checks it
independently of the solver that found it, and ``to_dict()`` for the report.  The report's
sections on them live in
:mod:`designkit.report.sections`.
"""

from designkit.certificates.base import LyapunovCertificate, Verdict
from designkit.certificates.local import LocalStabilityResult, local_stability
from designkit.certificates.lyapunov import (
    SOSLyapunovCertificate,
    certify_lyapunov,
    lyapunov_summary,
    sos_lyapunov,
)
from designkit.certificates.observer import (
    DecayRateCertificate,
    GainSynthesisResult,
    ObserverIdentityCertificate,
    PolytopeDualCertificate,
    best_alpha,
    decay_rate_curve,
    decay_rate_lmi,
    paper_observer_certificate,
    polytope_dual_certificate,
    synthesize_gain,
)

__all__ = [
    "LyapunovCertificate",
    "Verdict",
    "ObserverIdentityCertificate",
    "DecayRateCertificate",
    "PolytopeDualCertificate",
    "GainSynthesisResult",
    "paper_observer_certificate",
    "decay_rate_lmi",
    "polytope_dual_certificate",
    "synthesize_gain",
    "decay_rate_curve",
    "best_alpha",
    "LocalStabilityResult",
    "local_stability",
    "SOSLyapunovCertificate",
    "sos_lyapunov",
    "certify_lyapunov",
    "lyapunov_summary",
]
