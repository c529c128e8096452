"""Certificates: observer-error LMIs, local stability, Lyapunov/SOS and cell bounds, Theorem 2's α₀.

One concept per module; each imports only modules later in this list:
``general`` (the verdict on a design for any problem: a designed observer gain, the law's region,
the coupled loop's local stability; Theorem 2's applicability),
``design`` (the verdict on one drone design: law, observer, α, B), ``dissipation`` (the sharper α₀
from identity (10)), ``semiglobal`` (Theorem 2's α₀ by the paper's Lemma 1 chain),
``lyapunov`` (engine dispatch), ``strict_search`` (W chosen for
the smallest α₀), ``centre_region`` (the centre case at an input bound: a quartic weak-focus
Lyapunov function, its region proved on polar boxes and cells), ``region`` (the certified
region of a feedback law: local exponential stability and a sublevel set proved on interval
cells), ``cells`` (interval cell certificates), ``strict`` (the W families),
``feedback_field`` (the system (9)), ``lemma1``
(Lemma 1's threshold), ``sos_annulus`` (SOS certificates), ``piecewise`` (polynomial pieces
of a law), ``observer`` (error LMIs), ``local`` (Section 3.1), ``sos`` (exact ℚ arithmetic),
``intervals`` (outward-rounded intervals), ``base``.

Every certificate carries the data that proves it, ``verify() -> Verdict`` that re-checks it
independently of the solver that found it, and ``to_dict()`` for the report.  The report's
sections on them live in
:mod:`designkit.report.sections`.
"""

from designkit.certificates.base import LyapunovCertificate, Verdict
from designkit.certificates.local import LocalStabilityResult, local_stability
from designkit.certificates.lyapunov import certify_lyapunov, lyapunov_summary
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
from designkit.certificates.sos_annulus import SOSLyapunovCertificate, sos_lyapunov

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
