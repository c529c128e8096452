"""A strict Lyapunov certificate on an annulus for the feedback system (9), by the engine that fits.

Section 3.3 needs V and levels c_in < c_out with L_f V ≤ −m < 0 on {c_in ≤ V ≤ c_out} and
G ≥ sup |∂V/∂x̃| there.  Two engines give them:

* a law with a piecewise-rational sympy view → the SOS certificate of
  :mod:`designkit.certificates.sos_annulus` (exact rational re-verification);
* any other law with an interval enclosure → a strict W chosen for the smallest α₀ and certified
  by interval cells (:mod:`designkit.certificates.strict_search`, :mod:`designkit.certificates.cells`).

:func:`certify_lyapunov` dispatches, :func:`lyapunov_summary` gives the CLI/report keys.
"""

from __future__ import annotations

import time
from typing import Any

from designkit.certificates.base import LyapunovCertificate, Verdict
from designkit.certificates.piecewise import (
    PiecewisePolyField,
    Region,
    has_piecewise_rational_view,
    piecewise_field,
)
from designkit.certificates.sos_annulus import SOSLyapunovCertificate, failed_certificate, sos_lyapunov
from designkit.certificates.strict_search import certify_strict_lyapunov
from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem

__all__ = ["certify_lyapunov", "lyapunov_summary", "LYAPUNOV_STATEMENT",
           # re-exported from the modules that define them (their historical import path)
           "PiecewisePolyField", "Region", "SOSLyapunovCertificate", "piecewise_field",
           "sos_lyapunov", "has_piecewise_rational_view"]


def certify_lyapunov(problem: Problem, law: FeedbackLaw, *, degree: int = 6, quick: bool = False,
                     **kw: Any) -> LyapunovCertificate:
    """A strict Lyapunov certificate on an annulus for (9), by the engine that fits the law.

    A piecewise-rational sympy view → :func:`sos_lyapunov` (degree ``degree``; ``quick`` uses 4);
    otherwise interval cells: :func:`designkit.certificates.strict_search.certify_strict_lyapunov`
    for the disc x̄² + ȳ² ≤ 25 r² and ψ = 1 (W and its levels chosen for the smallest α₀).

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The feedback law.
    degree : int, optional
        Degree of the SOS Lyapunov function (2, 4, 6 or 8).
    quick : bool, optional
        Degree 4 instead of ``degree`` (SOS engine only).
    **kw : Any
        Passed to :func:`sos_lyapunov` (SOS engine only).

    Returns
    -------
    LyapunovCertificate
        An :class:`SOSLyapunovCertificate` or a
        :class:`~designkit.certificates.cells.CellLyapunovCertificate`; a failure of either engine
        (including an exception) is a certificate with status ``"failed"`` and the reason.  Never
        raises.
    """
    t0 = time.perf_counter()
    try:
        if has_piecewise_rational_view(law):
            return sos_lyapunov(problem, law, degree=4 if quick else degree, **kw)
        r = problem.r
        return certify_strict_lyapunov(problem, law, 25 * r * r, 1.0)
    except Exception as exc:  # noqa: BLE001
        return failed_certificate(law, "failed", f"{type(exc).__name__}: {exc}", t0)


def lyapunov_summary(cert: LyapunovCertificate) -> dict[str, Any]:
    """The CLI/report keys: V, levels, m, G, status, solve_time_s, verified (+ details).

    Parameters
    ----------
    cert : LyapunovCertificate
        The certificate; its cached verdict (``data["verdict"]``) is used when present, else
        ``verify()`` runs.

    Returns
    -------
    dict
        The keys above, plus the SOS details (degree, radii, regions, solver records) when present.
    """
    v = cert.data.get("verdict") if isinstance(cert.data.get("verdict"), Verdict) else cert.verify()
    out = {
        "V": str(cert.V), "levels": [float(x) for x in cert.levels], "m": cert.m, "G": cert.G,
        "status": cert.status, "solve_time_s": cert.solve_time_s, "verified": bool(v.verified),
        "law": cert.law_name, "method": cert.method, "message": cert.message,
        "verification": v.to_dict(),
    }
    d = cert.data
    for k in ("degree", "rho_in", "rho_out", "regions", "backoff", "warm_start"):
        if k in d:
            out[k] = d[k]
    if "solves" in d:
        out["solves"] = d["solves"]
        out["fallbacks"] = sum(1 for s in d["solves"] if s.get("fallback"))
    return out


LYAPUNOV_STATEMENT = ("For the law's feedback system (9) there are V and levels c_in < c_out with "
                      "L_f V ≤ −m < 0 on the annulus {c_in ≤ V ≤ c_out} and |∂V/∂x̃| ≤ G there "
                      "(the m and G of Section 3.3).")
