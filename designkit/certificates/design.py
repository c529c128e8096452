"""One verdict about *a design*: is (law, observer, α, B, ψ) covered by Theorem 2's certificate?

A design is a feedback law u(ẑ₂, ẑ₃), the paper's observer (6) with K' = (α, 2, 0), a value of α
and a set of initial states B = {z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k, ‖ẑ(0) − z(0)‖ ≤ ψ}.  It is *certified*
when every ingredient of the conclusion of Theorem 2 checks for it:

1. boundedness from B for this α — the dissipation certificate
   (:mod:`designkit.certificates.dissipation`) verifies and α ≥ α₀(B, ψ) (α₀ carries a 1e−9
   relative margin, so α = α₀ satisfies the strict inequality of step (iv));
2. GAS of the feedback system (9) for the law (the hypothesis of Section 3.2), by the law's
   structural certificate (:func:`designkit.feedback.gas.half_plane_gas_certificate`);
3. observability of (C, A + u_max B − KC) for every α > 0 (Section 3.2, exact determinant);
4. local asymptotic stability at P* (Section 3.1, :func:`designkit.certificates.local.local_stability`).

When it is not certified the verdict says what is certified instead: the smallest certified α
for this B and ψ (α₀ itself) and the largest ψ certified at this α for the same D_k (bisection on
:meth:`~designkit.certificates.dissipation.DissipationCertificate.alpha_0_for`, which reuses the
same cells — they do not depend on ψ — so that number is as rigorous as α₀).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from designkit.certificates.base import Verdict
from designkit.certificates.dissipation import DissipationCertificate
from designkit.certificates.local import local_stability
from designkit.feedback.gas import half_plane_gas_certificate
from designkit.observers.constant_gain import validate_alpha

__all__ = ["DesignVerdict", "design_verdict", "largest_certified_psi"]


@dataclass(frozen=True)
class DesignVerdict:
    """The verdict on one design (module docstring).

    Attributes
    ----------
    certified : bool
        Every ingredient checks and α ≥ α₀.
    alpha, psi, level, levels : float, float, float or None, tuple
        The design's α, ψ, the disc level x̄² + ȳ² ≤ ``level`` inside D_k and (c_in, c_out).
    alpha_0, alpha_0_paper : float, float or None
        The certified α₀ (dissipation) and the paper's proof's value (Lemma 1 chain).
    ingredients : dict
        name → {"ok": bool, "detail": str}.
    largest_psi : float or None
        Largest ψ certified at this α for the same D_k (None when none is).
    law : str
        The law's name.
    observer : dict
        The observer (kind, gain, α).
    message : str
        The verdict in words (what is certified instead when not certified).
    choice : str
        Why this design is the report's default (empty otherwise).
    extra : dict
        Further JSON entries (e.g. the empirical thresholds).
    """

    certified: bool
    law: str
    observer: dict[str, Any]
    alpha: float
    psi: float
    level: float | None
    levels: tuple[float, float]
    alpha_0: float
    alpha_0_paper: float | None
    ingredients: dict[str, dict[str, Any]]
    largest_psi: float | None
    message: str
    choice: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the ``design`` block of ``certificate.json``).

        Returns
        -------
        dict
            ``certified``, ``law``, ``observer``, ``alpha``, ``psi``, ``level``, ``levels``,
            ``alpha_0``, ``alpha_0_paper``, ``alpha_ge_alpha_0``, ``ingredients``,
            ``smallest_certified_alpha``, ``largest_certified_psi``, ``message``, ``choice``.
        """
        return {"certified": self.certified, "law": self.law, "observer": self.observer,
                "alpha": self.alpha, "psi": self.psi, "level": self.level,
                "levels": list(self.levels), "alpha_0": _num(self.alpha_0),
                "alpha_0_paper": _num(self.alpha_0_paper),
                "alpha_ge_alpha_0": bool(math.isfinite(self.alpha_0) and self.alpha >= self.alpha_0),
                "ingredients": self.ingredients,
                "smallest_certified_alpha": _num(self.alpha_0),
                "largest_certified_psi": _num(self.largest_psi), "message": self.message,
                "choice": self.choice, **self.extra}


def _num(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def largest_certified_psi(dc: DissipationCertificate, alpha: float, *, rel_tol: float = 1e-6,
                          psi_max: float = 1e3) -> float | None:
    """The largest ψ with α₀(ψ) ≤ α on the certificate's W, levels and cells (bisection).

    α₀(ψ) = ψ²/(2Φ(ψ)) increases with ψ (κ_ψ is a supremum over |e| ≤ ψ), so the set of
    certified ψ is an interval (0, ψ*]; the returned value is a lower end of the final bracket.

    Parameters
    ----------
    dc : DissipationCertificate
        A verified certificate (its cells do not depend on ψ).
    alpha : float
        α > 0.
    rel_tol : float
        Relative width of the final bracket.
    psi_max : float
        Upper end of the search.

    Returns
    -------
    float or None
        ψ* (a certified value), ``psi_max`` if even that is certified, None if no ψ is.

    Raises
    ------
    ValueError
        If ``alpha`` is not positive.
    """
    a = validate_alpha(alpha)
    if dc.status != "ok":
        return None
    lo, hi = 0.0, float(psi_max)
    if dc.alpha_0_for(hi) <= a:
        return hi
    probe = dc.psi
    while dc.alpha_0_for(probe) > a:
        probe /= 2
        if probe < 1e-9:
            return None
    lo = probe
    while hi - lo > rel_tol * lo:
        mid = 0.5 * (lo + hi)
        if dc.alpha_0_for(mid) <= a:
            lo = mid
        else:
            hi = mid
    return lo


def design_verdict(dc: DissipationCertificate, alpha: float, *, verdict: Verdict | None = None,
                   alpha_0_paper: float | None = None, local: Any = None, choice: str = ""
                   ) -> DesignVerdict:
    """Decide whether the design (dc.law, the paper's observer at α, B of ``dc``) is certified.

    Parameters
    ----------
    dc : DissipationCertificate
        The boundedness certificate for B (law, W, levels, ψ).
    alpha : float
        The design's α.
    verdict : Verdict or None
        ``dc.verify()`` if already run (run here otherwise).
    alpha_0_paper : float or None
        The paper's proof's α₀ for the same B (reported beside, not used for the verdict).
    local : LocalStabilityResult or None
        Section 3.1's result if already computed (computed here at this α otherwise).
    choice : str
        Why this design was chosen (shown on the page).

    Returns
    -------
    DesignVerdict

    Raises
    ------
    ValueError
        If ``alpha`` is not a positive number.
    """
    a = validate_alpha(alpha)
    v = dc.verify() if verdict is None else verdict
    ing: dict[str, dict[str, Any]] = {}
    ing["boundedness_certificate"] = {"ok": bool(dc.status == "ok" and v.verified),
                                      "detail": f"{dc.status}; verify: {v.message}"}
    try:
        gas = half_plane_gas_certificate(dc.problem, dc.law)
        ing["law_gas"] = {"ok": bool(gas.get("ok")), "detail": gas.get("method", "")}
    except Exception as exc:  # noqa: BLE001 - an ingredient that cannot be checked is not ok
        ing["law_gas"] = {"ok": False, "detail": f"{type(exc).__name__}: {exc}"}
    es = dc.checks.get("error_structure", {})
    obs = es.get("observability", {})
    um = f"{dc.problem.u_max:g}"
    ing["observability_at_u_max"] = {
        "ok": bool(obs.get(um, {}).get("observable_for_all_alpha_gt_0")),
        "detail": f"det of the observability matrix at u = {um}: {obs.get(um, {}).get('det', '?')}"}
    loc = local if local is not None else local_stability(dc.problem, dc.law, alpha=a)
    ing["local_stability"] = {"ok": bool(getattr(loc, "status", "") == "ok"),
                              "detail": str(getattr(loc, "conclusion", "") or getattr(
                                  loc, "message", ""))}
    ing_ok = all(x["ok"] for x in ing.values())
    above = bool(math.isfinite(dc.alpha_0) and a >= dc.alpha_0)
    certified = bool(ing_ok and above)
    big_psi = largest_certified_psi(dc, a) if ing_ok else None
    c_in, c_out = dc.levels
    if certified:
        msg = (f"certified: α = {a:g} ≥ α₀ = {dc.alpha_0:.4g} for B (D_k = {{W ≤ {c_in:.4g}}} ⊇ "
               f"disc x̄² + ȳ² ≤ {dc.level:g}, ψ = {dc.psi:g}); every solution from B stays in "
               f"D_(k+1) = {{W ≤ {c_out:.4g}}} and converges to the target")
    elif not ing_ok:
        bad = [k for k, x in ing.items() if not x["ok"]]
        msg = f"not certified: ingredient(s) {', '.join(bad)} do not check"
    else:
        alt = (f"at α = {a:g} the same D_k is certified for ψ ≤ {big_psi:.4g}"
               if big_psi is not None else f"at α = {a:g} no ψ is certified for this D_k")
        msg = (f"not certified: α = {a:g} < α₀ = {dc.alpha_0:.4g} for ψ = {dc.psi:g}; certified "
               f"instead: α ≥ {dc.alpha_0:.4g} for this B, or {alt}")
    return DesignVerdict(
        certified=certified, law=dc.law.name,
        observer={"kind": "constant", "gain": "K' = (α, 2, 0) (paper, Section 2.2)", "alpha": a},
        alpha=a, psi=dc.psi, level=dc.level, levels=dc.levels, alpha_0=dc.alpha_0,
        alpha_0_paper=alpha_0_paper, ingredients=ing, largest_psi=big_psi, message=msg,
        choice=choice)
