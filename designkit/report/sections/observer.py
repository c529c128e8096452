"""Report section ``"observer"``: identity (10), decay rates, λ(α) with its maximizer, the polytope
dual and the LMI gain synthesis (Sections 2.2 and 3.1).

The section's status is the library's verdict :meth:`ObserverCertificates.verify
<designkit.certificates.observer.ObserverCertificates.verify>` (identity (10), the decay-rate LMI
and the polytope dual all re-verify), the same one ``designkit certify observer`` prints.
"""

from __future__ import annotations

import numpy as np

from designkit.certificates.observer import (
    best_alpha,
    claim_observer_identity,
    claim_polytope_singular,
    decay_rate_curve,
    observer_certificates,
    synthesize_gain,
)
from designkit.report.context import ReportContext
from designkit.report.sections import observer_design
from designkit.sections import SectionResult

__all__ = ["section"]

TITLE = "Observer-error certificates (Sections 2.2, 3.1)"


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"observer"``: the certificates of K(α) at u = u*, the curve λ(α), the synthesis.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, observer, α, quick: 12 instead of 30 points on λ(α)).

    Returns
    -------
    SectionResult
        Key ``"observer"``; status ``"ok"`` exactly when the library's verdict on the three
        certificates is verified, ``"failed"`` (with the message) otherwise or when a
        computation raises.
    """
    if ctx.is_designed:  # a problem other than the drone: the gain designed by LMI
        return observer_design.section(ctx)
    if ctx.observer is None or ctx.observer.name != "paper":
        return SectionResult(key="observer", title=TITLE, status="failed",
                             message=f"the observer section certifies the paper's family "
                                     f"K(α) = (αI + A')C'; this report's observer is "
                                     f"{getattr(ctx.observer, 'name', None)!r}")
    try:
        return _section(ctx)
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="observer", title="Observer-error certificates", status="failed",
                             message=f"{type(exc).__name__}: {exc}")


def _section(ctx: ReportContext) -> SectionResult:
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    s = ctx.problem.system
    um = ctx.problem.u_target
    alpha = ctx.alpha
    certs = observer_certificates(s, alpha, [um])  # the paper's family, as ctx.observer
    ident, rate, poly = certs.identity, certs.decay_rate, certs.polytope
    a_star, r_star = best_alpha(s, um)
    alphas = np.geomspace(0.1, 50.0, 12 if ctx.quick else 30) * (um if um > 0 else 1.0)
    alphas = np.unique(np.concatenate([alphas, [alpha, a_star]]))
    curve = decay_rate_curve(s, alphas, um)
    synth = synthesize_gain(s, um)
    fig = Figure(figsize=(6.0, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    ax.semilogx(curve["alpha"], curve["spectral_rate"], "-", label="−max Re λ(A + u_max B − K(α)C)")
    ax.semilogx(curve["alpha"], curve["lmi_rate"], "o", ms=3, label="LMI-certified rate (common P)")
    ax.axvline(a_star, color="0.5", ls="--", lw=0.8)
    ax.plot([a_star], [r_star], "k*", ms=9, label=f"maximizer α* = {a_star:.4g}, λ* = {r_star:.4g}")
    ax.axvline(alpha, color="C3", ls=":", lw=0.8, label=f"α = {alpha:g}")
    ax.set_xlabel("α")
    ax.set_ylabel("decay rate λ at u = u_max")
    ax.set_title("Observer-error decay rate λ(α), K' = (α, 2, 0)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    claims = [claim_observer_identity(s), claim_polytope_singular(s, (alpha,))]
    verdict = certs.verify()
    poly_verified = bool(verdict.details["polytope"]["verified"])
    data = {
        "alpha": float(alpha),
        "identity_10": ident.to_dict(),
        "decay_rate": rate.to_dict(),
        "spectral_abscissa": -rate.spectral_rates[0],
        "polytope": {**poly.to_dict(), "feasible": poly.primal_feasible, "dual_verified": poly_verified},
        "curve": curve,
        "maximizer": {"alpha_star": a_star, "rate_star": r_star,
                      "method": "golden section on the spectral rate; LMI rate on the grid"},
        "gain_synthesis": synth.to_dict(),
    }
    ok = verdict.verified
    return SectionResult(
        key="observer", title=TITLE, data=data,
        figures={"observer_decay_rate": fig}, claims=claims, status="ok" if ok else "failed",
        message="" if ok else "a certificate did not re-verify",
        text=(f"At u = u_max the error decays at rate {rate.decay_rate:.6g} (LMI, common P; spectral "
              f"{rate.spectral_rates[0]:.6g}); the best α of the paper's family is {a_star:.4g} "
              f"(rate {r_star:.4g}). On the polytope u ∈ [−u_max, u_max] no common quadratic decay "
              "exists: the dual certificate is the unobservable direction ε₃ at u = 0."),
    )
