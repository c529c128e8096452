"""Certificates: observer-error LMIs, local stability, Lyapunov/SOS and cell bounds, Theorem 2's α₀.

Every certificate carries the data that proves it, ``verify() -> Verdict`` that re-checks it
independently of the solver that found it, and ``to_dict()`` for the report.
"""

from designkit.certificates.base import LyapunovCertificate, Verdict

__all__ = ["LyapunovCertificate", "Verdict"]
