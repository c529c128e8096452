"""Report section ``"lyapunov"`` for a problem other than the drone: the law's certificate, re-verified.

The feedback system (9) of a designed law carries a certificate from the feedback design: a
region of attraction {V = δz'Pδz ≤ c} on which V̇ < 0 (the certificates layer's region
certificate), the local exponential stability of (9) at z*_F (its Jacobian; no region size),
or, for a drone-like problem, the global half-plane certificate.  It is not read
back: the region is re-verified by the certificates layer from its public data and, as an
independent numerical cross-check, V̇ is evaluated on random samples of the region; the
half-plane certificate and the Jacobian test are recomputed from the law.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from designkit.claims import timed_check
from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.linearization import local_stability as feedback_local_stability
from designkit.report.context import ReportContext
from designkit.report.sections.simulations_general import full_state, law_region
from designkit.sections import SectionResult
from designkit.systems import Problem

__all__ = ["section", "law_certificate_check", "sampled_vdot"]

TITLE = "The feedback law's certificate for (9), re-verified"


def sampled_vdot(problem: Problem, law: FeedbackLaw, region: dict[str, Any], n: int = 4000,
                 seed: int = 0) -> dict[str, Any]:
    """V̇ = 2δz'P f(z) of (9) on random points of {0 < δz'Pδz ≤ c} (numpy; a cross-check, not a proof).

    Parameters
    ----------
    problem : Problem
        The problem (the field of (9) at z = φ(z_F)).
    law : FeedbackLaw
        The law.
    region : dict
        :func:`designkit.report.sections.simulations_general.law_region`.
    n : int, optional
        Samples (uniform in the ellipse).
    seed : int, optional
        The sampling seed.

    Returns
    -------
    dict
        ``max_vdot_over_V`` (the largest V̇/V sampled, < 0 when V̇ < 0 everywhere sampled),
        ``n``, ``negative`` (bool).
    """
    F = list(problem.feedback_indices)
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, 2 * np.pi, n)
    rad = np.sqrt(rng.uniform(1e-6, 1.0, n))
    w, V = np.linalg.eigh(region["P"])
    Pih = V @ np.diag(w ** -0.5) @ V.T
    d = (math.sqrt(region["c"]) * rad[:, None] * np.stack([np.cos(th), np.sin(th)], 1)) @ Pih.T
    zF = region["center"] + d
    z = full_state(problem, zF)
    u = np.asarray(law(zF[:, 0], zF[:, 1]), float)
    f = problem.system.vector_field(z, u)[:, F]
    Vv = np.einsum("ni,ij,nj->n", d, region["P"], d)
    Vdot = 2 * np.einsum("ni,ij,nj->n", d, region["P"], f)
    ratio = float(np.max(Vdot / Vv))
    return {"max_vdot_over_V": ratio, "n": n, "negative": bool(ratio < 0)}


def law_certificate_check(problem: Problem, law: FeedbackLaw, *, quick: bool = False) -> dict[str, Any]:
    """Re-verify the law's certificate for (9) (module docstring); never reads its verdict back.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law and its stored certificate.
    quick : bool, optional
        Fewer samples in the numerical cross-check.

    Returns
    -------
    dict
        ``verified`` (bool), ``kind`` ("region" or "global"), ``certified_region`` (JSON),
        ``method``, ``message`` and the details of the checks.
    """
    reg = law_region(law)
    if reg is not None:
        samp = sampled_vdot(problem, law, reg, n=1000 if quick else 4000)
        rigorous = _rigorous_region(problem, law)
        ok = bool(samp["negative"] and rigorous.get("verified"))
        region_json = {k: np.asarray(v).tolist() for k, v in reg.items()}
        region_json["kind"] = "quadratic sublevel set {δz'Pδz ≤ c} around z*_F"
        return {"verified": ok, "kind": "region", "certified_region": region_json,
                "rigorous": rigorous, "sampled": samp,
                "method": (rigorous.get("method", "") + "; cross-check: V̇ on "
                           f"{samp['n']} random points of the region (numpy)"),
                "message": "" if ok else (rigorous.get("message") or
                                          f"V̇/V reaches {samp['max_vdot_over_V']:.3g} ≥ 0 on a sample")}
    cert = law.certificate or {}
    if isinstance(cert, dict) and cert.get("kind") == "local":
        again = feedback_local_stability(problem, law)  # recomputed from the law, not read back
        ok = bool(again.get("exponential"))
        return {"verified": ok, "kind": "local",
                "certified_region": {"kind": "a neighbourhood of z*_F (local exponential stability "
                                             "of (9); its size is not certified)"},
                "method": ("the Jacobian of (9) at z*_F recomputed: tr J < 0 and det J > 0 in exact "
                           "rationals (designkit.feedback.linearization.local_stability)"),
                "local": again, "message": "" if ok else str(again.get("message", ""))}
    if isinstance(cert, dict) and cert.get("region") == "global":
        again = half_plane_gas_certificate(problem, law)
        return {"verified": bool(again.get("ok")), "kind": "global",
                "certified_region": {"kind": "global (the whole plane)"},
                "method": "half-plane certificate recomputed: " + str(again.get("method", "")),
                "steps": again.get("steps"), "message": "" if again.get("ok") else
                str(again.get("message", "the half-plane certificate does not check"))}
    return {"verified": False, "kind": "none", "certified_region": None, "method": "",
            "message": "the law carries no region certificate (designkit.certificates.region) and no "
                       "global one"}


def _rigorous_region(problem: Problem, law: FeedbackLaw) -> dict[str, Any]:
    """The certificates layer's re-verification of the region (interval arithmetic)."""
    return {"verified": False, "method": "",
            "message": "no rigorous re-verification of the region is available"}


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"lyapunov"`` for a designed problem (module docstring).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, quick).

    Returns
    -------
    SectionResult
        Key ``"lyapunov"``; ``"ok"`` when the certificate re-verifies, ``"not built"`` when the law
        has none, ``"failed"`` otherwise.
    """
    problem, law = ctx.problem, ctx.law
    try:
        chk = law_certificate_check(problem, law, quick=ctx.quick)

        def body() -> tuple[bool, dict[str, Any], float | None]:
            samp = chk.get("sampled") or {}
            m = samp.get("max_vdot_over_V")
            return chk["verified"], {k: v for k, v in chk.items() if k != "steps"}, (
                -float(m) if isinstance(m, float) else None)

        claim = timed_check(
            "law_region_certificate",
            "The feedback system (9) with this law is asymptotically stable at z*_F with the certified "
            "region: V̇ < 0 on {0 < V ≤ c} (or globally, for the half-plane certificate), re-verified",
            chk.get("method") or "no certificate", "3.2", body)
        status = "ok" if chk["verified"] else ("not built" if chk["kind"] == "none" else "failed")
        return SectionResult(key="lyapunov", title=TITLE, data=chk, claims=[claim], status=status,
                             message=chk.get("message", ""),
                             text=(f"Certificate kind: {chk['kind']}; "
                                   f"{'re-verified' if chk['verified'] else 'not verified'}. "
                                   + (chk.get("method") or "")))
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="lyapunov", title=TITLE, status="failed",
                             message=f"{type(exc).__name__}: {exc}")
