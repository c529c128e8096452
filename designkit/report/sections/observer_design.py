"""Report section ``"observer"`` for a problem other than the drone: the gain designed by LMI.

The design is :func:`designkit.observers.design_observer` (held by the report's context): a
constant K with P ≻ 0, γ ≥ 0 and P(A + uB − KC) + (·)'P ⪯ −γC'C at both input bounds (so ‖ε‖_P
never increases on [u_min, u_max]) and A + u*B − KC Hurwitz with a certified decay rate — or
the certificate that no such gain exists (the structural reason and the dual of the LMI) and the
way out.  This section re-checks the record from its numbers alone
(:func:`designkit.certificates.general.recheck_observer_record`: numpy eigenvalues at the bounds
and on a grid of inputs, exact Routh–Hurwitz) and draws the LMI's and the error matrix's
eigenvalues over the input range.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from designkit.certificates.general import recheck_observer_record
from designkit.claims import timed_check
from designkit.observers.design import ObserverDesign
from designkit.report.context import ReportContext
from designkit.sections import SectionResult
from designkit.systems import Problem

__all__ = ["section", "observer_record"]

TITLE = "The observer: a gain designed by LMI (‖ε‖_P non-increasing on the input range)"

NOT_USED = ("the gain K(u) = K₀ + uK₁ is certified but not used by the report's stages: they take a "
            "constant gain K (or a family K(α)); simulate or certify it with "
            "ObserverDesign.input_affine_observer")


def observer_record(design: ObserverDesign, problem: Problem) -> dict[str, Any]:
    """The ``design.observer`` entry of ``certificate.json`` for a designed observer.

    Parameters
    ----------
    design : ObserverDesign
        The design (certified or not).
    problem : Problem
        Its problem (the record is re-checked against this system's A, B, C).

    Returns
    -------
    dict
        ``kind``, ``status``, ``K`` (n × p, the gain used at u*), ``P``, ``gamma``,
        ``decay_rate``, ``dual_verified`` (None unless infeasible or a gain K(u), for which it
        is the certificate that no constant gain exists), ``verified`` (the record
        re-checked; False for a certified gain K(u) = K₀ + uK₁, which the report's stages do not
        use — the message says so), ``message``.
    """
    rec = design.to_dict()
    if design.gain_kind == "input_affine":  # certified, but no constant K for the report's stages
        return {"kind": rec["kind"], "status": rec["status"], "K": None, "P": rec["P"],
                "gamma": rec["gamma"], "decay_rate": rec["decay_rate"],
                "dual_verified": rec["dual_verified"],  # that no constant gain decreases strictly
                "verified": False,
                "message": rec["message"] + f" ({NOT_USED}; its own re-check: "
                           + ("verified" if rec["verification"]["verified"] else "NOT verified") + ")"}
    check = recheck_observer_record(problem.system, problem.u_target, rec)
    return {"kind": rec["kind"], "status": rec["status"], "K": rec["K"], "P": rec["P"],
            "gamma": rec["gamma"], "decay_rate": rec["decay_rate"],
            "dual_verified": check.get("dual_verified") if rec["status"] == "infeasible" else None,
            "verified": bool(check.get("verified")),
            "message": rec["message"] + ("" if check.get("verified") else
                                         f" (re-check: {check.get('message', '')})")}


def _family_text(d: ObserverDesign) -> str:
    """The designed family K(α) = K₀ + αK₁ in words, or why there is none."""
    f = d.family
    if f is None:
        return f"No gain family K(α) = K₀ + αK₁ with (K₁)_F = 0: {d.family_reason}."
    v = d.verify_family()

    def r(a: Any) -> Any:
        return np.round(np.asarray(a, float), 6).tolist()

    return (f"Gain family (Theorem 2's structure): K(α) = K₀ + αK₁, K₀ = {r(np.ravel(f['K0']))}, "
            f"K₁ = P⁻¹C' = {r(np.ravel(f['K1']))} ((K₁)_F = 0), P = {r(f['P'])}; "
            f"P(A + uB − K(α)C) + (·)'P ⪯ −γ(α)C'C at both bounds with γ(α) = γ₀ + 2α, "
            f"γ₀ = {f['gamma0']:.4g}; α_default = {f['alpha_default']:.6g} (decay rate "
            f"{f['decay_rate_default']:.6g} at u*, certified by its own LMI); {f['structure']}; "
            "re-checked from its numbers: " + ("yes" if v["verified"] else f"NO ({v['message']})") + ".")


def _figure(problem: Problem, design: ObserverDesign) -> Any:
    """max Re λ(A + uB − KC) and λ_max of the P-LMI over u ∈ [u_min, u_max]."""
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    s = problem.system
    us = np.linspace(s.u_min, s.u_max, 401)
    K, P = design.K, 0.5 * (design.P + design.P.T)
    CC = s.C.T @ s.C
    re = [float(np.max(np.linalg.eigvals(s.A + u * s.B - K @ s.C).real)) for u in us]
    lmi = [float(np.max(np.linalg.eigvalsh(P @ (s.A + u * s.B - K @ s.C)
                                           + (s.A + u * s.B - K @ s.C).T @ P + design.gamma * CC)))
           for u in us]
    fig = Figure(figsize=(6.4, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(us, re, "C0-", label="max Re λ(A + uB − KC)")
    ax.plot(us, lmi, "C1--", label="λ_max(P(A + uB − KC) + (·)'P + γC'C) ≤ 0")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.axvline(problem.u_target, color="C3", ls=":", lw=0.9, label=f"u* = {problem.u_target:g}")
    ax.set_xlabel("u")
    ax.set_title("designed gain K over the input range", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"observer"`` for a designed gain: the design, its re-check, its claims.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs; ``ctx.observer_design`` is the design.

    Returns
    -------
    SectionResult
        Key ``"observer"``; ``"ok"`` when the gain is certified and its record re-checks;
        ``"not applicable"`` when the certified gain is affine in the input, K(u) = K₀ + uK₁ (the
        report's stages take a constant gain; the message says so); ``"failed"`` when no gain
        exists (the message names the reason and the way out, the data carry the certificate of
        why) or a computation raises.  The text and data show the gain family K(α) = K₀ + αK₁
        (K₀, K₁, P, γ(α) = γ₀ + 2α, α_default) or why there is none.
    """
    try:
        return _section(ctx)
    except Exception as exc:  # noqa: BLE001 - a section reports its failure, never raises
        return SectionResult(key="observer", title=TITLE, status="failed",
                             message=f"{type(exc).__name__}: {exc}")


def _section(ctx: ReportContext) -> SectionResult:
    d = ctx.observer_design
    problem = ctx.problem
    if d is None:
        return SectionResult(key="observer", title=TITLE, status="failed",
                             message="no observer design in the report's context")
    rec = d.to_dict()
    check = recheck_observer_record(problem.system, problem.u_target, rec)
    data: dict[str, Any] = {"design": rec, "recheck": check, "record": observer_record(d, problem)}
    s = problem.system
    if d.status == "certified" and d.gain_kind == "input_affine":
        ver = rec["verification"]
        ia = rec["input_affine"]
        return SectionResult(
            key="observer", title=TITLE, data=data, status="not applicable",
            message=f"the observer design is certified ({d.message}) but {NOT_USED.split(' but ', 1)[1]}",
            text=(f"No constant gain exists for {problem.name}; the design is a gain affine in the input, "
                  f"K(u) = K₀ + uK₁ with K₀ = {np.round(np.ravel(ia['K0']), 6).tolist()}, K₁ = "
                  f"{np.round(np.ravel(ia['K1']), 6).tolist()}, P(A + uB − K(u)C) + (·)'P ⪯ −γC'C at both "
                  f"bounds (γ = {d.gamma:.4g}) and A + u*B − K(u*)C decaying at rate {d.decay_rate:.6g}; "
                  "re-checked from its numbers: " + ("yes" if ver["verified"] else f"NO ({ver['message']})")
                  + ". " + NOT_USED + "."))
    if d.status == "certified":
        def lmi_body() -> tuple[bool, dict[str, Any], float | None]:
            tol = check["tolerance"]
            return (bool(check["verified"]),
                    {k: check[k] for k in ("P_min_eigenvalue", "gamma", "lmi_max_eigenvalue",
                                           "grid_max_eigenvalue", "grid_points", "tolerance")},
                    float(tol - max(check["lmi_max_eigenvalue"])))

        def hurwitz_body() -> tuple[bool, dict[str, Any], float | None]:
            ok = bool(check["hurwitz_exact"] and check["spectral_abscissa"] < 0)
            return ok, {"spectral_abscissa": check["spectral_abscissa"],
                        "hurwitz_exact": check["hurwitz_exact"],
                        "certified_decay_rate": d.decay_rate}, -float(check["spectral_abscissa"])

        claims = [
            timed_check("observer_error_norm_non_increasing",
                        f"For the designed K and P: P ≻ 0 and P(A + uB − KC) + (·)'P ⪯ −γC'C (γ = "
                        f"{d.gamma:.4g}) at u = {s.u_min:g} and u = {s.u_max:g}, hence for every "
                        "u in between (affine in u): ‖ε‖_P never increases",
                        "numpy eigenvalues at both bounds (and a brute-force grid of inputs), "
                        "tolerance 1e−7·max(1, ‖P‖); margin = tolerance − λ_max", "3.3 (P-norm)",
                        lmi_body),
            timed_check("observer_hurwitz_at_target",
                        f"A + u*B − KC is Hurwitz at u* = {problem.u_target:g}",
                        "numpy eigenvalues and exact Routh–Hurwitz over ℚ (entries as stored); "
                        "margin = −max Re λ", "3.1", hurwitz_body),
        ]
        ok = bool(check["verified"])
        figs = {"observer_over_inputs": _figure(problem, d)}
        text = (f"K = {np.round(d.K.ravel(), 6).tolist()} (n × p = {s.n} × {s.p}); P has "
                f"eigenvalues {np.round(np.linalg.eigvalsh(0.5 * (d.P + d.P.T)), 6).tolist()}; "
                f"γ = {d.gamma:.4g}; A + u*B − KC decays at rate {d.decay_rate:.6g} (certified by its "
                f"own LMI) — spectral rate {-check['spectral_abscissa']:.6g}"
                + (f"; ‖ε‖_P decays at rate β = {d.details['uniform_decay_rate']:.6g} for every "
                   "admissible input (one P with P(A + uB − KC) + (·)'P ⪯ −2βP at both bounds)"
                   if d.details.get("design") == "uniform decay" else "")
                + ". The paper's family K(α) = (αI + A')C' is not used for this problem. "
                + _family_text(d))
        data["family"] = rec["family"]
        data["family_reason"] = rec["family_reason"]
        data["family_verification"] = (rec["verification"] or {}).get("family")
        return SectionResult(key="observer", title=TITLE, data=data, claims=claims, figures=figs,
                             status="ok" if ok else "failed",
                             message="" if ok else f"the designed gain does not re-check: "
                                                   f"{check.get('message', '')}", text=text)

    def infeasible_body() -> tuple[bool, dict[str, Any], float | None]:
        ver = d.verify()
        ok = bool(ver.get("verified"))
        smin = check.get("S_min_eigenvalue")
        return ok, {"structural_verified": ver.get("structural_verified"),
                    "dual_verified": check.get("dual_verified"),
                    "dual_S_min_eigenvalue": smin,
                    "structural": (d.structural or {}).get("reason")}, \
            (float(smin) if isinstance(smin, float) and math.isfinite(smin) else None)

    claims = [timed_check(
        "observer_no_dissipative_gain",
        f"No constant gain K makes ‖ε‖_P non-increasing for every u ∈ [{s.u_min:g}, {s.u_max:g}] "
        "(a certificate of why re-checks)",
        "the structural reason recomputed exactly (unobservable Jordan block / growth at a singular "
        "input) and the dual of the LMI re-checked with numpy eigenvalues",
        "3.3 (P-norm)", infeasible_body)] if d.status == "infeasible" else []
    return SectionResult(
        key="observer", title=TITLE, data=data, claims=claims, status="failed",
        message=(f"no observer for {problem.name}: the observer design has no solution ({d.status}): "
                 f"{d.message}" + (f". Way out: {d.way_out}" if d.way_out else "")),
        text=("The observer design searched for a constant gain whose error is non-increasing in a "
              "P-norm at every admissible input; the certificate of why none exists is in the data "
              "(structural, dual)."))
