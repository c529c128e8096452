"""The verdict on a design for any problem: a designed observer gain, a law and its region.

For a problem other than the paper's drone the observer is a fixed gain K found by LMI
(:func:`designkit.observers.design_observer`) and there is no α to raise, so Theorem 2's
semi-global α₀ does not apply (:func:`theorem2_applicability` says why).  What is certified
instead is local, and :data:`CERTIFIED_MEANS` states it exactly: ``design.certified`` is true when

1. **observer** — the gain's record re-checks outside the solver (:func:`recheck_observer_record`,
   from the numbers alone): P ≻ 0, γ ≥ 0 and P(A + uB − KC) + (·)'P + γC'C ⪯ 0 at u = u_min and
   u = u_max (numpy eigenvalues, tolerance 1e−7·max(1, ‖P‖)), hence on [u_min, u_max] since it
   is affine in u (the error is non-increasing in ‖·‖_P for every admissible input); and
   M* = A + u*B − KC is Hurwitz, by numpy eigenvalues and exactly (Routh–Hurwitz on the rationals
   of the double-precision entries);
2. **law** — the feedback system (9) has a re-verified certificate at z*_F: the law's region
   certificate (a sublevel set {δz'Pδz ≤ c} on which V̇ < 0, :mod:`designkit.certificates.region`;
   in the centre case a sublevel set of a quartic weak-focus Lyapunov function,
   :mod:`designkit.certificates.centre_region`; the stated level is proved again from scratch,
   not read back) or, for a drone-like problem, the global half-plane certificate recomputed
   (:func:`law_certificate_check`);
3. **coupled loop** — (7) is locally stable at (z*, ẑ = z*) by its Jacobian
   (:func:`designkit.certificates.local.coupled_local_stability`): exponentially (every
   eigenvalue in Re < 0), or in the centre case asymptotically through the center manifold
   {ε = 0}, which then rests on 2.

The certified region is the law's: solutions of (9) from it converge; for the coupled loop (7)
with ẑ(0) ≠ z(0) the certificate is local (a neighbourhood of (z*, z*) whose size is not
computed), and the report's simulations from the law's region with ẑ(0) ≠ z(0) illustrate it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import sympy as sp

from designkit.certificates.cells import _leaf_boxes
from designkit.certificates.centre_region import REGION_KIND as CENTRE_REGION_KIND
from designkit.certificates.centre_region import certify_centre_region, parse_polynomial
from designkit.certificates.region import certify_law_region
from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.linearization import local_stability as feedback_local_stability
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.simulation import z_from_reduced
from designkit.systems import Problem, StateAffineSystem

__all__ = ["CERTIFIED_MEANS", "recheck_observer_record", "theorem2_applicability",
           "general_design_verdict", "hurwitz_exact", "law_region", "full_state", "sampled_vdot",
           "law_certificate_check", "with_region_certificate"]

CERTIFIED_MEANS = (
    "design.certified (a problem other than the paper's drone) means: (1) the observer's P and K "
    "re-check outside the solver — P ≻ 0, γ ≥ 0 and P(A + uB − KC) + (A + uB − KC)'P + γC'C ⪯ 0 at "
    "u = u_min and u = u_max (numpy eigenvalues), hence on the whole input range, so ‖ε‖_P never "
    "increases, and A + u*B − KC is Hurwitz (numpy eigenvalues and exact Routh–Hurwitz); (2) the "
    "feedback system (9) has a certificate at z*_F that is recomputed, not read back (the law's "
    "region {δz'Pδz ≤ c} with V̇ < 0, or the drone-like half-plane certificate); (3) the coupled "
    "loop (7) is locally stable at (z*, ẑ = z*) by its Jacobian — exponentially when every "
    "eigenvalue has Re < 0, or, in the centre case, asymptotically through the center manifold "
    "{ε = 0}, resting on (2). Theorem 2's semi-global α₀ needs a gain family K(α); a fixed designed "
    "gain has none, so the coupled loop's guarantee is local and the region certified is the law's.")

_TOL = 1e-7


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)


def hurwitz_exact(M: np.ndarray) -> bool:
    """Whether every eigenvalue of M has Re < 0, decided exactly (Routh–Hurwitz over ℚ).

    The entries are taken as the rationals equal to their double-precision values, so the
    verdict is exact for the matrix as stored.

    Parameters
    ----------
    M : (n, n) array_like
        The matrix.

    Returns
    -------
    bool
        True when all Hurwitz determinants of det(sI − M) are > 0.
    """
    Mq = sp.Matrix([[sp.Rational(float(v)) for v in row] for row in np.atleast_2d(np.asarray(M, float))])
    n = Mq.shape[0]
    s = sp.Symbol("s")
    c = sp.Poly((s * sp.eye(n) - Mq).det(), s).all_coeffs()

    def a(k: int) -> sp.Expr:
        return c[k] if 0 <= k <= n else sp.Integer(0)

    H = sp.Matrix(n, n, lambda i, j: a(2 * j - i + 1))
    return all(H[:k, :k].det() > 0 for k in range(1, n + 1))


def _as_array(v: Any, shape: tuple[int, int], name: str) -> np.ndarray:
    arr = np.array(v, dtype=float)
    if arr.ndim == 1 and shape[1] == 1:
        arr = arr.reshape(-1, 1)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite {shape[0]} × {shape[1]} matrix; got shape {arr.shape}")
    return arr


def recheck_observer_record(system: StateAffineSystem, u_target: float, record: dict[str, Any],
                            *, n_grid: int = 201) -> dict[str, Any]:
    """Re-check an observer design from its JSON record alone (K, P, γ), outside the solver.

    For ``status == "certified"``: P ≻ 0 (numpy eigenvalues), γ ≥ 0, λ_max of
    P(A + uB − KC) + (·)'P + γC'C ≤ tol·max(1, ‖P‖) at u_min and u_max (numpy eigenvalues) —
    and, as a brute-force cross-check of the affine-in-u argument, on ``n_grid`` inputs in
    [u_min, u_max] — and M* = A + u*B − KC Hurwitz by numpy eigenvalues and exactly
    (:func:`hurwitz_exact`).  For ``status == "infeasible"``: the dual (Z₁, Z₂) re-checked
    (Zᵢ ⪰ 0, C(Z₁ + Z₂) = 0, tr = 1, Σ(MᵢZᵢ + ZᵢMᵢ') ⪰ 0 within tol).

    Parameters
    ----------
    system : StateAffineSystem
        The system (5) whose A, B, C are used (not the record's).
    u_target : float
        u*.
    record : dict
        :meth:`designkit.observers.design.ObserverDesign.to_dict` (or the same keys).
    n_grid : int, optional
        Inputs of the brute-force grid.

    Returns
    -------
    dict
        ``verified`` and the margins (``lmi_max_eigenvalue`` at the bounds, ``grid_max_eigenvalue``,
        ``P_min_eigenvalue``, ``spectral_abscissa``, ``hurwitz_exact``) or, for an infeasible
        design, ``dual_verified`` and its margins; ``message`` says what failed.
    """
    A, B, C = (np.asarray(m, float) for m in (system.A, system.B, system.C))
    n, p = system.n, system.p
    status = record.get("status")
    if status == "certified":
        try:
            K = _as_array(record.get("K"), (n, p), "K")
            P = _sym(_as_array(record.get("P"), (n, n), "P"))
            gamma = float(record.get("gamma") or 0.0)
        except (TypeError, ValueError) as exc:
            return {"verified": False, "message": f"the record's gain does not parse: {exc}"}
        pmin = float(np.min(np.linalg.eigvalsh(P)))
        scale = max(1.0, float(np.max(np.abs(P))))
        CC = C.T @ C

        def lmi(u: float) -> float:
            M = A + u * B - K @ C
            return float(np.max(np.linalg.eigvalsh(_sym(P @ M + M.T @ P + gamma * CC))))

        ends = [lmi(u) for u in (system.u_min, system.u_max)]
        grid = [lmi(u) for u in np.linspace(system.u_min, system.u_max, n_grid)]
        Ms = A + float(u_target) * B - K @ C
        abscissa = float(np.max(np.linalg.eigvals(Ms).real))
        exact = hurwitz_exact(Ms)
        tol = _TOL * scale
        ok = (pmin > 0 and gamma >= 0 and max(ends) <= tol and max(grid) <= tol and abscissa < 0
              and exact)
        why = []
        if not pmin > 0:
            why.append(f"P is not positive definite (λ_min = {pmin:.3g})")
        if max(ends) > tol:
            why.append(f"the LMI fails at an input bound (λ_max = {max(ends):.3g} > {tol:.1g})")
        if max(grid) > tol:
            why.append(f"the LMI fails inside the input range (λ_max = {max(grid):.3g})")
        if not (abscissa < 0 and exact):
            why.append(f"A + u*B − KC is not Hurwitz (max Re λ = {abscissa:.3g}, exact {exact})")
        return {"verified": bool(ok), "P_min_eigenvalue": pmin, "gamma": gamma,
                "lmi_max_eigenvalue": ends, "grid_max_eigenvalue": max(grid), "grid_points": n_grid,
                "tolerance": tol, "spectral_abscissa": abscissa, "decay_rate_spectral": -abscissa,
                "hurwitz_exact": bool(exact), "message": "; ".join(why)}
    if status == "infeasible":
        dual = record.get("dual")
        out: dict[str, Any] = {"verified": False, "dual_verified": False}
        if isinstance(dual, dict) and "Z" in dual and "inputs" in dual:
            try:
                Z = [_sym(_as_array(z, (n, n), "Z")) for z in dual["Z"]]
                us = [float(u) for u in dual["inputs"]]
            except (TypeError, ValueError) as exc:
                out["message"] = f"the dual does not parse: {exc}"
                return out
            S = sum((A + u * B) @ Zi + Zi @ (A + u * B).T for u, Zi in zip(us, Z, strict=True))
            zmin = min(float(np.min(np.linalg.eigvalsh(Zi))) for Zi in Z)
            cz = float(np.max(np.abs(C @ sum(Z))))
            tr = float(np.trace(sum(Z)))
            smin = float(np.min(np.linalg.eigvalsh(_sym(S))))
            bounds_ok = sorted(us) == [system.u_min, system.u_max]
            ok = zmin >= -_TOL and cz <= _TOL and abs(tr - 1) <= _TOL and smin >= -_TOL and bounds_ok
            out.update(dual_verified=bool(ok), verified=bool(ok), Z_min_eigenvalue=zmin, C_Z=cz,
                       trace=tr, S_min_eigenvalue=smin, at_input_bounds=bounds_ok,
                       message="" if ok else "the dual certificate does not re-check")
        else:
            out["message"] = "the record has no dual certificate"
        return out
    return {"verified": False, "message": f"the observer design is {status!r}: nothing to re-check"}


def theorem2_applicability(problem: Problem, observer: ConstantGainObserver | None,
                           P: Any = None) -> dict[str, Any]:
    """Whether Theorem 2's α₀, generalized to a P-norm (Lemma 1 in ‖·‖_P), applies to ``observer``.

    The paper's argument needs a *family* K(α) = K₀ + αK₁ along which (i) the error is
    non-increasing in a fixed P-norm for every admissible u with an output dissipation γ(α) that
    grows without bound in α — P(A + uB − K(α)C) + (·)'P ⪯ −γ(α)C'C, so ∫|Cε|² ≤ ‖ε(0)‖²_P/γ(α)
    (identity (10): P = I, γ = 2α) — while (ii) the injection of the error into the feedback
    coordinates, (K(α)C)_F, does not grow with α ((K₁)_F = 0: for the drone, K₁ = C' = e₁ and
    F = (2, 3)).  Then the band-crossing cost of the dissipation bound is fixed while the available
    ∫|Cε|² shrinks like 1/α, and α₀ exists.  A fixed gain (K₁ = 0) has no α to raise.

    Parameters
    ----------
    problem : Problem
        The problem (its feedback coordinates F).
    observer : ConstantGainObserver or None
        The report's observer.
    P : (n, n) array_like or None, optional
        The matrix of the fixed gain's non-increasing error norm.  With it the reason also says
        whether a family could exist in that norm: γ(α) ≥ cα (c > 0) forces PK₁ = C'M with
        M + M' ⪰ cI (for x = y + k, k ∈ ker C, x'(PK₁C + C'K₁'P)x ≥ c|Cy|² for every k needs
        K₁'Pk = 0, i.e. range(PK₁) ⊥ ker C), so (K₁)_F = 0 exactly when (P⁻¹C')_F = 0.

    Returns
    -------
    dict
        ``applies`` (bool), ``reason`` ("not applicable: …" when it does not apply) and, with
        ``P``, ``family_possible`` and ``P_inv_Ct_F`` ((P⁻¹C')_F).
    """
    if observer is None:
        return {"applies": False, "reason": "not applicable: there is no observer"}
    if not observer.depends_on_alpha:
        out: dict[str, Any] = {"applies": False, "reason": (
            "not applicable: the observer is a fixed gain K (designed by LMI), not a family "
            "K(α) = K₀ + αK₁; Theorem 2's α₀ (Lemma 1 in the P-norm) needs a family whose output "
            "dissipation γ(α) in P(A + uB − K(α)C) + (·)'P ⪯ −γ(α)C'C grows with α while the "
            "injection (K(α)C)_F into the feedback coordinates stays fixed ((K₁)_F = 0)")}
        if P is not None:
            F = list(problem.feedback_indices)
            Pm = np.asarray(P, float)
            v = np.linalg.solve(0.5 * (Pm + Pm.T), problem.system.C.T)[F, :]
            possible = bool(np.max(np.abs(v)) <= 1e-12 * max(1.0, float(np.max(np.abs(Pm)))))
            out["family_possible"] = possible
            out["P_inv_Ct_F"] = v.tolist()
            out["reason"] += (
                "; in this P-norm a family with γ(α) ≥ cα needs K₁ = P⁻¹C'M (M + M' ≻ 0), and "
                + ("(P⁻¹C')_F = 0, so K(α) = K + αP⁻¹C' would be one (not built by this report)"
                   if possible else
                   f"(P⁻¹C')_F = {np.round(v, 6).tolist()} ≠ 0: raising α would inject into the "
                   "feedback coordinates, so no such family exists in this norm"))
        return out
    F = list(problem.feedback_indices)
    if np.any(observer.K1[F, :] != 0):
        return {"applies": False, "reason": (
            "not applicable: α enters the feedback coordinates ((K₁)_F ≠ 0), so the injection "
            "−(K(α)Cε)_F grows with α and the dissipation bound gives no α₀")}
    return {"applies": True, "reason": "the family has (K₁)_F = 0; the P-norm dissipation bound applies"}


def general_design_verdict(problem: Problem, *, observer: dict[str, Any], law: dict[str, Any],
                           local: dict[str, Any], claims: list[dict[str, Any]],
                           theorem2: dict[str, Any]) -> dict[str, Any]:
    """``certificate.json``'s ``design`` for a problem other than the drone (:data:`CERTIFIED_MEANS`).

    Parameters
    ----------
    problem : Problem
        The problem.
    observer : dict
        ``{"kind", "status", "K", "P", "gamma", "decay_rate", "dual_verified", "verified",
        "message"}``: the observer design and whether its record re-checked
        (:func:`recheck_observer_record`).
    law : dict
        ``{"name", "smoothness", "certified_region", "verified", "message"}``: the law and
        whether its certificate was recomputed and holds.
    local : dict
        ``{"ok", "kind", "rate", "message"}``: the coupled loop's local stability.
    claims : list of dict
        ``{"id", "status"}`` of the claims the verdict rests on.
    theorem2 : dict
        :func:`theorem2_applicability`.

    Returns
    -------
    dict
        ``observer``, ``law``, ``alpha`` (None), ``certified``, ``claims``, ``ingredients``,
        ``certified_means``, ``theorem2``, ``message``.
    """
    ing = {
        "observer": {"ok": bool(observer.get("status") == "certified" and observer.get("verified")),
                     "detail": observer.get("message") or ""},
        "law_certificate": {"ok": bool(law.get("verified")), "detail": law.get("message") or ""},
        "coupled_local_stability": {"ok": bool(local.get("ok")), "detail": local.get("message") or ""},
    }
    claims_ok = bool(claims) and all(c.get("status") == "PASS" for c in claims)
    certified = bool(all(x["ok"] for x in ing.values()) and claims_ok)
    if certified:
        kind = local.get("kind")
        how = (f"locally exponentially stable at (z*, ẑ = z*), rate {local.get('rate'):.4g}"
               if kind == "exponential" and isinstance(local.get("rate"), float)
               else "locally asymptotically stable at (z*, ẑ = z*) (centre case)")
        msg = (f"certified for {problem.name}: the observer's error never increases in ‖·‖_P on "
               f"[{problem.system.u_min:g}, {problem.system.u_max:g}] and decays at u* (rate "
               f"{_fmt(observer.get('decay_rate'))}); the law's certificate holds; the coupled loop is "
               f"{how}")
    else:
        bad = [k for k, x in ing.items() if not x["ok"]]
        if not claims_ok:
            bad.append("claims " + ", ".join(c["id"] for c in claims if c.get("status") != "PASS")
                       if claims else "no claims")
        first = next((ing[k]["detail"] for k in ing if not ing[k]["ok"] and ing[k]["detail"]), "")
        msg = f"not certified for {problem.name}: {', '.join(bad)} do not hold" + (
            f" ({first})" if first else "")
    return {"kind": "designed", "observer": observer, "law": law, "alpha": None,
            "certified": certified, "claims": claims, "ingredients": ing,
            "certified_means": CERTIFIED_MEANS, "theorem2": theorem2, "message": msg}


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else str(v)


def law_region(law: FeedbackLaw) -> dict[str, Any] | None:
    """The law's certified quadratic region {δz'Pδz ≤ c} around z*_F, from its certificate, or None.

    For the centre case (:data:`~designkit.certificates.centre_region.REGION_KIND`, a sublevel
    set of a quartic V) the ellipse returned is the one the certificate proved to lie inside its
    region ({δ'P_Eδ ≤ c_E}, ``inscribed_ellipse``), with ``kind`` saying so: plots and initial
    states drawn from it lie in the certified region, and V̇ is not 2δ'P_E f there.

    Parameters
    ----------
    law : FeedbackLaw
        The law (its ``certificate``, as stored by the feedback design).

    Returns
    -------
    dict or None
        ``{"P": (2, 2) array, "c": float, "center": (2,) array}`` when the certificate describes
        such a region with P ≻ 0 and c > 0 (plus ``kind`` = "inscribed ellipse of …" in the
        centre case); None otherwise.
    """
    cert = law.certificate or {}
    reg = cert.get("certified_region") if isinstance(cert, dict) else None
    if not isinstance(reg, dict) or reg.get("status", cert.get("status", "certified")) != "certified":
        return None
    kind = None
    if reg.get("kind") == CENTRE_REGION_KIND:
        ell = reg.get("inscribed_ellipse")
        if not isinstance(ell, dict):
            return None
        reg = {"P": ell.get("P"), "c": ell.get("c"), "center": reg.get("center", law.target)}
        kind = f"inscribed ellipse of the {CENTRE_REGION_KIND}"
    try:
        P = np.array(reg["P"], float).reshape(2, 2)
        c = float(reg.get("c", reg.get("level")))
        center = np.array(reg.get("center", law.target), float).reshape(2)
    except (KeyError, TypeError, ValueError):
        return None
    if not (np.all(np.isfinite(P)) and math.isfinite(c) and c > 0
            and float(np.min(np.linalg.eigvalsh(0.5 * (P + P.T)))) > 0):
        return None
    out: dict[str, Any] = {"P": 0.5 * (P + P.T), "c": c, "center": center}
    if kind is not None:
        out["kind"] = kind
    return out


def full_state(problem: Problem, zF: np.ndarray) -> np.ndarray:
    """z with z_F = ``zF`` (rows), on the invariant manifold when the problem has one.

    Parameters
    ----------
    problem : Problem
        The problem.
    zF : (N, 2) array
        The feedback coordinates.

    Returns
    -------
    ndarray
        (N, n) states: z* with z_F replaced, or the embedding z = φ(z_F) when the problem has
        invariant relations.

    Raises
    ------
    ValueError
        When the problem has relations but no planar embedding whose states are z_F.
    """
    F = list(problem.feedback_indices)
    s = problem.system
    if not s.relations:
        z = np.tile(problem.z_target, (zF.shape[0], 1))
        z[:, F] = zF
        return z
    # the embedding z = φ(w) with the reduced state w = z_F (the feedback reads the model's states)
    red, coords = problem.reduced, problem.coordinates
    if red is None or coords is None or len(red.states) != 2:
        raise ValueError("the problem has invariant relations but no planar embedding z = φ(z_F) to "
                         "put z(0) on its manifold")
    z = z_from_reduced(problem, zF)
    if not np.allclose(z[:, F], zF, atol=1e-12):
        raise ValueError("the feedback coordinates are not the embedded model's states: z(0) cannot be "
                         "built from z_F(0)")
    return z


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


def with_region_certificate(problem: Problem, law: FeedbackLaw) -> FeedbackLaw:
    """The law with its region certificate for (9) attached (computed when it carries none).

    A law whose ``certificate`` already states a certified region (a sublevel set, the centre
    case's quartic sublevel set or the global half-plane argument) is returned unchanged;
    otherwise :func:`designkit.certificates.region.certify_law_region` is run and its
    ``to_dict()`` stored as the law's certificate (the feedback design's record, if any, kept
    under ``synthesis``).  When that quadratic certificate does not apply because the
    linearization is a centre (u* at an input bound, ∇λ(z_F*) = 0),
    :func:`designkit.certificates.centre_region.certify_centre_region` is run instead (the
    quadratic engine's reason kept under ``quadratic``).
    Nothing stored is believed later: :func:`law_certificate_check` re-proves it.

    Parameters
    ----------
    problem : Problem
        The problem.
    law : FeedbackLaw
        The law.

    Returns
    -------
    FeedbackLaw
        The law with ``certificate`` holding the region (status "certified", "failed" or
        "not applicable", with the message).
    """
    cert = law.certificate if isinstance(law.certificate, dict) else {}
    reg = cert.get("certified_region")
    if (cert.get("status") == "certified" and isinstance(reg, dict)
            and reg.get("kind") in ("sublevel set", "global", CENTRE_REGION_KIND)) \
            or cert.get("region") == "global":
        return law
    try:
        quad = certify_law_region(problem, law)
        region = quad.to_dict()
        if quad.status == "not applicable" and quad.local.get("centre"):
            # the centre case: the quartic weak-focus certificate (designkit.certificates.centre_region)
            centre = certify_centre_region(problem, law)
            region = centre.to_dict() | {"quadratic": {"status": quad.status, "message": quad.message}}
    except Exception as exc:  # noqa: BLE001 - a law the region engine cannot read: a status, not a crash
        region = {"kind": "none", "status": "failed", "ok": False, "certified_region": None,
                  "message": f"the region certificate could not be computed: {type(exc).__name__}: {exc}"}
    if "synthesis" in cert:
        region["synthesis"] = cert["synthesis"]
    return dataclasses.replace(law, certificate=region)


def law_certificate_check(problem: Problem, law: FeedbackLaw, *, quick: bool = False) -> dict[str, Any]:
    """Re-verify the law's certificate for (9); never reads its verdict back.

    * a sublevel set {δz'Pδz ≤ c}: the level c is proved again from scratch
      (:func:`designkit.certificates.region.certify_law_region` with ``level=c``, its interval
      cells, then its ``verify()``), the P found must equal the stated one, and V̇ is sampled on
      random points of the region as an independent numerical cross-check;
    * the global half-plane certificate: recomputed from the law's sympy view;
    * the centre case (a sublevel set of a quartic weak-focus V,
      :mod:`designkit.certificates.centre_region`): the stated level re-proved from scratch with
      its ``verify()``, V recomputed and compared exactly, V̇ = ∇V·f sampled on the region;
    * anything else (no region, a refused level): not verified, with the reason.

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
        ``verified`` (bool), ``kind`` ("sublevel set", "global", the centre kind or "none"),
        ``certified_region``
        (JSON), ``method``, ``message`` and the details of the checks.
    """
    cert = law.certificate if isinstance(law.certificate, dict) else {}
    creg = cert.get("certified_region")
    if isinstance(creg, dict) and creg.get("kind") == CENTRE_REGION_KIND:
        return _centre_certificate_check(problem, law, cert, quick=quick)
    reg = law_region(law)
    if reg is not None:
        again = certify_law_region(problem, law, level=float(reg["c"]))
        ver = again.verify()
        same_p = again.P is not None and bool(np.allclose(again.P, reg["P"], rtol=1e-9, atol=1e-12))
        samp = sampled_vdot(problem, law, reg, n=1000 if quick else 4000)
        ok = bool(again.status == "certified" and ver.verified and same_p and samp["negative"])
        why = [] if ok else [m for m in (
            "" if again.status == "certified" else f"the level does not re-prove: {again.message}",
            "" if ver.verified else f"verify(): {ver.message}",
            "" if same_p else "the recomputed P differs from the stated one",
            "" if samp["negative"] else f"V̇/V reaches {samp['max_vdot_over_V']:.3g} ≥ 0 on a sample")
            if m]
        return {"verified": ok, "kind": "sublevel set", "certified_region": again.certified_region(),
                "level": float(reg["c"]), "P": reg["P"].tolist(), "center": reg["center"].tolist(),
                "reproved": {"status": again.status, "n_cells": int(len(again.leaves)),
                             "verification": ver.to_dict()},
                "sampled": samp,
                "method": ("the stated level re-proved by interval cells (certify_law_region with the "
                           "level given) and verify(); P recomputed and compared; cross-check: V̇ on "
                           f"{samp['n']} random points of the region (numpy)"),
                "message": "; ".join(why)}
    reg_d = cert.get("certified_region") if isinstance(cert.get("certified_region"), dict) else {}
    if cert.get("region") == "global" or reg_d.get("kind") == "global":
        again = half_plane_gas_certificate(problem, law)
        return {"verified": bool(again.get("ok")), "kind": "global",
                "certified_region": {"kind": "global",
                                     "statement": "the whole plane (half-plane Lyapunov/LaSalle argument)"},
                "method": "half-plane certificate recomputed: " + str(again.get("method", "")),
                "steps": again.get("steps"), "message": "" if again.get("ok") else
                str(again.get("message", "the half-plane certificate does not check"))}
    loc = feedback_local_stability(problem, law)
    return {"verified": False, "kind": "none", "certified_region": None, "local": loc,
            "method": "", "message": (
                "no certified region for (9): " + str(cert.get("message") or "the law carries no region "
                                                    "certificate") + (
                    "" if not loc.get("exponential") else
                    " (the Jacobian test alone gives local exponential stability, no region)"))}


def _centre_certificate_check(problem: Problem, law: FeedbackLaw, cert: dict[str, Any], *,
                              quick: bool) -> dict[str, Any]:
    """:func:`law_certificate_check` for the centre case: the stated level re-proved from scratch.

    :func:`~designkit.certificates.centre_region.certify_centre_region` is run again with the
    stated level (V, c₄ and every box recomputed from the law), its ``verify()`` re-checks the
    result (exact identities, mpmath.iv on the polar boxes, intervals on the cells), the V found
    must equal the stated one (both parsed, compared exactly), and V̇ = ∇V·f is sampled on random
    points of the region with f from the problem's numpy field at the law's numpy view — an
    independent numerical cross-check of the polynomial identity (1 + Q)V̇ = ∇V·G.
    """
    creg = cert["certified_region"]
    method = ("the stated level re-proved by certify_centre_region (level given: V, c₄, polar boxes and "
              "cells recomputed) and verify() (exact homological identities, mpmath.iv on the polar boxes, "
              "outward-rounded intervals on the cells); V compared exactly; cross-check: V̇ = ∇V·f on random "
              "points of the region (numpy field of the problem)")
    try:
        c = float(creg["level"])
        V_stated = parse_polynomial(creg["V"], "certified_region.V")
    except (KeyError, TypeError, ValueError) as exc:
        return {"verified": False, "kind": CENTRE_REGION_KIND, "certified_region": creg, "method": method,
                "message": f"the stated region does not parse: {str(exc)[:160]}"}
    again = certify_centre_region(problem, law, level=c)
    ver = again.verify()
    same_v = bool(again.V) and sp.expand(parse_polynomial(again.V, "V") - V_stated) == 0
    samp = _sampled_centre(problem, law, again, n=1000 if quick else 4000) if again.ok else {
        "negative": False, "n": 0, "max_vdot": None}
    ok = bool(again.status == "certified" and ver.verified and same_v and samp["negative"])
    why = [] if ok else [m for m in (
        "" if again.status == "certified" else f"the level does not re-prove: {again.message}",
        "" if ver.verified else f"verify(): {ver.message}",
        "" if same_v else "the recomputed V differs from the stated one",
        "" if samp["negative"] else f"V̇ reaches {samp.get('max_vdot')} ≥ 0 on a sample") if m]
    return {"verified": ok, "kind": CENTRE_REGION_KIND, "certified_region": again.certified_region(),
            "level": c, "V": creg.get("V"), "c4": creg.get("c4"), "center": list(law.target),
            "reproved": {"status": again.status, "n_cells": int(len(again.leaves)),
                         "n_polar_boxes": int(len(again.polar_leaves)), "verification": ver.to_dict()},
            "sampled": samp, "method": method, "message": "; ".join(why)}


def _sampled_centre(problem: Problem, law: FeedbackLaw, cert: Any, n: int, seed: int = 0) -> dict[str, Any]:
    """V̇ = ∇V·f of (9) at random points of K = {δ ∈ S : V ≤ c}, δ ≠ 0 (numpy; a cross-check)."""
    F = list(problem.feedback_indices)
    V = parse_polynomial(cert.V, "V")
    d1, d2 = sorted(V.free_symbols, key=str)
    fV = sp.lambdify((d1, d2), [V, sp.diff(V, d1), sp.diff(V, d2)], "numpy")
    xlo, xhi, ylo, yhi = _leaf_boxes(cert.grid, cert.leaves[cert.methods != 3])
    lo, hi = np.array([xlo.min(), ylo.min()]), np.array([xhi.max(), yhi.max()])
    rng = np.random.default_rng(seed)
    pts = np.zeros((0, 2))
    for _ in range(50):
        d = rng.uniform(lo, hi, size=(4 * n, 2))
        Vv = np.asarray(fV(d[:, 0], d[:, 1])[0], float)
        pts = np.concatenate([pts, d[(Vv <= cert.level) & (np.abs(d).max(axis=1) > 0)]])
        if len(pts) >= n:
            break
    pts = pts[:n]
    zF = np.asarray(law.target) + pts
    z = full_state(problem, zF)
    u = np.asarray(law(zF[:, 0], zF[:, 1]), float)
    f = problem.system.vector_field(z, u)[:, F]
    _, gx, gy = (np.broadcast_to(np.asarray(v, float), (len(pts),)) for v in fV(pts[:, 0], pts[:, 1]))
    vdot = gx * f[:, 0] + gy * f[:, 1]
    mx = float(np.max(vdot)) if len(vdot) else None
    return {"n": int(len(pts)), "max_vdot": mx, "negative": bool(len(vdot) > 0 and mx < 0)}
