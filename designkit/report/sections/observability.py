"""Report section ``"observability"``: ranks, the singular input set, Figure 1, the Gramian along (7).

The frozen ranks of (C, A + uB), the singular input set, the nonlinear rank condition, the
indistinguishable pairs of Figure 1 and the sliding-window Gramian along the closed loop (7)
from the paper's initial state.  The Gramian needs the closed loop simulated, which is why this
section sits in the report layer, above the simulator, and not in :mod:`designkit.observability`.
"""

from __future__ import annotations

import math
import traceback
from typing import Any

import numpy as np

from designkit.analysis.loop_input import closed_loop_input
from designkit.claims import timed_check
from designkit.feedback.law import FeedbackLaw
from designkit.observability.diagnostics import summary
from designkit.observability.error_pair import error_pair_observability
from designkit.observability.figures import figure1, gramian_figure
from designkit.observability.frozen import rank_scan
from designkit.observability.gramian import sliding_gramian
from designkit.observability.loop import PAPER_X0, PAPER_ZHAT0, z0_from_original_state
from designkit.observability.pairs import figure1_pairs
from designkit.report.context import ReportContext
from designkit.sections import SectionResult
from designkit.systems import Problem

__all__ = ["section", "observability_section", "gramian_along_loop", "DEFAULT_ENGINE"]

DEFAULT_ENGINE = "auto"
"""Closed-loop engine for the report: "auto" = the shared simulator; "scipy" = the DOP853 reference
integration of (7) in :mod:`designkit.analysis.loop_input` (never a silent fallback)."""


def gramian_along_loop(
    problem: Problem, law: FeedbackLaw, alpha: float, *, t_final: float = 40.0,
    window: float = 0.5, step: float = 0.01, stride: int = 1, engine: str = DEFAULT_ENGINE,
) -> tuple[dict[str, Any], Any, Any]:
    """Sliding-window Gramian along the closed loop from the paper's initial state.

    Returns (data, loop, sliding).  For each zero crossing t_c of u: the smallest λ_min over the
    windows whose centre lies within T/2 of t_c, and its ratio to the median λ_min over all
    windows; and whether the global minimum of λ_min lies within T of a crossing.  The window
    must be short against the time u spends near 0 (a window that also covers |u| ≈ u_max does
    not see the crossing), hence the default T = 0.5 for u_max = 1.

    Parameters
    ----------
    problem : Problem
        The problem (5).
    law : FeedbackLaw
        The feedback law of the loop (7).
    alpha : float
        α of the paper's gain K' = (α, 2, 0) in the loop.
    t_final : float, optional
        The horizon of the loop.
    window : float, optional
        The Gramian's window length T.
    step : float, optional
        The Magnus step of the Gramian and the spacing of the window centres.
    stride : int, optional
        Keep every ``stride``-th window.
    engine : str, optional
        The closed-loop integrator (see :data:`DEFAULT_ENGINE`).

    Returns
    -------
    tuple
        (data: JSON-ready dict, loop: ClosedLoopInput, sliding: SlidingGramian).
    """
    loop = closed_loop_input(problem, law, alpha, t_final=t_final, engine=engine,  # type: ignore[arg-type]
                             n_samples=int(round(t_final / (step / 10))) + 1)
    sg = sliding_gramian(problem.system, loop.signal(), 0.0, t_final, window, step=step,
                         stride=stride)
    med = float(np.median(sg.lambda_min))
    crossings = loop.zero_crossings()
    dips = []
    for tc in crossings:
        near = np.abs(sg.t_center - tc) <= 0.5 * sg.window + 1e-12
        if np.any(near):
            k = int(np.flatnonzero(near)[np.argmin(sg.lambda_min[near])])
            dips.append({"t_crossing": float(tc), "t_center": float(sg.t_center[k]),
                         "lambda_min": float(sg.lambda_min[k]),
                         "ratio_to_median": float(sg.lambda_min[k] / med)})
    i_min = int(np.argmin(sg.lambda_min))
    at_crossing = bool(crossings.size) and bool(
        np.min(np.abs(crossings - sg.t_center[i_min])) <= sg.window)
    data = {
        "alpha": float(alpha),
        "law": law.name,
        "x0": list(PAPER_X0),
        "zhat0": list(PAPER_ZHAT0),
        "engine": loop.engine,
        "loop_status": loop.status,
        "t_final": float(t_final),
        "u_range": [float(np.min(loop.u)), float(np.max(loop.u))],
        "u_zero_crossings": [float(t) for t in crossings],
        "lambda_min_median": med,
        "dips_at_zero_crossings": dips,
        "global_min_at_zero_crossing": at_crossing,
        **sg.to_dict(),
        "method": "4th-order Magnus on Van Loan's block system (G)/(M4), step "
                  f"{sg.step:g}; u(t): {loop.signal().description}",
    }
    return data, loop, sg


def _error_pair_claim(problem: Problem, alpha: float) -> Any:
    """Claim: (C, A + uB − KC) is observable with Re λ < 0 at u = u_min and u = u_max, for this α."""

    def body() -> tuple[bool, dict[str, Any], float | None]:
        rows = error_pair_observability(problem.system, alpha)
        ok = all(r.pair.observable and r.max_real_part < 0 for r in rows)
        margin = min(min(r.pair.sigma_min - r.pair.tol, -r.max_real_part) for r in rows)
        return ok, {"rows": [r.to_dict() for r in rows]}, float(margin)

    return timed_check(
        "error_pair_observable_at_bounds",
        f"For α = {alpha:g} the error pair (C, A − A' + uB − αe₁₁) of Section 3.1 is observable at "
        "u = ±u_max and A + uB − KC is Hurwitz there (used by LaSalle in 3.1 and 3.2)",
        "numerical: rank and σ_min of obsv(A + uB − KC, C), eigenvalues of A + uB − KC; margin = "
        "min(σ_min − rank tolerance, −max Re λ)",
        "3.1, 3.2",
        body,
    )


def _designed_error_pair_claim(problem: Problem, K: np.ndarray) -> Any:
    """Claim: for the designed gain K, (C, A + uB − KC) is observable and Hurwitz at u_min and u_max."""

    def body() -> tuple[bool, dict[str, Any], float | None]:
        s = problem.system
        rows = []
        margin = math.inf
        for u in (s.u_min, s.u_max):
            M = s.A + u * s.B - K @ s.C
            O = np.vstack([s.C @ np.linalg.matrix_power(M, k) for k in range(s.n)])
            sv = np.linalg.svd(O, compute_uv=False)
            tol = max(O.shape) * np.finfo(float).eps * max(1.0, float(sv[0]))
            re = float(np.max(np.linalg.eigvals(M).real))
            rows.append({"u": u, "sigma_min": float(sv[-1]), "rank_tol": tol,
                         "observable": bool(sv[-1] > tol), "max_real_part": re})
            margin = min(margin, float(sv[-1]) - tol, -re)
        ok = all(r["observable"] and r["max_real_part"] < 0 for r in rows)
        return ok, {"K": np.asarray(K).tolist(), "rows": rows}, float(margin)

    return timed_check(
        "designed_error_pair_at_bounds",
        "For the designed gain K the error pair (C, A + uB − KC) is observable at u = u_min and "
        "u = u_max and A + uB − KC is Hurwitz there",
        "numerical: σ_min of obsv(A + uB − KC, C) against the rank tolerance, eigenvalues of "
        "A + uB − KC; margin = min(σ_min − rank tolerance, −max Re λ)",
        "3.1, 3.2",
        body,
    )


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"observability"`` with the report's settings: :func:`observability_section`.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, α, quick).

    Returns
    -------
    SectionResult
        Key ``"observability"``.
    """
    return observability_section(ctx)


def observability_section(ctx: ReportContext, *, engine: str = DEFAULT_ENGINE,
                          gramian_alpha: float = 3.0) -> SectionResult:
    """The "observability" section: frozen ranks, singular set, nonlinear rank, Figure-1 pairs,
    the Gramian along the closed loop from (3, 5, π/4), ẑ₀ = (−7, 5, 4), and the error pair.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs; the error pair uses ``ctx.alpha``, ``ctx.quick`` coarsens the grids.
    engine : str, optional
        The closed-loop integrator of the Gramian's loop (see :data:`DEFAULT_ENGINE`).
    gramian_alpha : float, optional
        α of the loop for the Gramian (default 3, the report contract's fixed setting, so the
        section does not move with the recommended α).

    Returns
    -------
    SectionResult
        Key ``"observability"``; a failure gives ``status="failed"`` with the message (never
        raises).
    """
    problem, law, alpha, quick = ctx.problem, ctx.law, ctx.alpha, ctx.quick
    section = SectionResult(key="observability", title="Observability")
    try:
        # a designed observer has no α: the summary's rows of the paper's family are shown at the
        # Gramian's fixed α, for reference, and the claim is about the gain the report uses
        data = summary(problem, alpha=gramian_alpha if alpha is None else alpha)
        scan = rank_scan(problem.system, 41 if quick else 201)
        data["rank_scan"] = scan.to_dict()
        figures: dict[str, Any] = {}
        messages = []
        if problem.original is not None and len(problem.original.states) == 3:
            pairs = figure1_pairs(problem.original, problem.reduced,
                                  n_samples=201 if quick else 401)
            data["indistinguishable_pairs"] = [p.to_dict() for p in pairs]
            figures["figure1"] = figure1(pairs)
        else:
            data["indistinguishable_pairs"] = None
            messages.append("no planar original model: Figure-1 pairs skipped")
        g = None
        try:
            if law is None:
                raise ValueError(ctx.unavailable.get("law", "no feedback law"))
            z0_from_original_state(problem, (3.0, 5.0, np.pi / 4))
            if problem.system.n != 3:
                raise ValueError(f"the paper's ẑ₀ = (−7, 5, 4) needs n = 3, not {problem.system.n}")
        except ValueError as exc:
            messages.append(f"Gramian along the loop skipped: the paper's initial state does not "
                            f"apply to this problem ({exc})")
        else:
            g, loop, sg = gramian_along_loop(problem, law, gramian_alpha,
                                             t_final=20.0 if quick else 40.0,
                                             step=0.02 if quick else 0.01, engine=engine)
            figures["gramian_along_loop"] = gramian_figure(loop, sg, gramian_alpha)
            if not g["u_zero_crossings"]:
                messages.append(f"u(t) does not cross 0 on this trajectory (range {g['u_range']})")
        data["gramian_along_loop"] = g
        if ctx.is_designed:
            data["paper_family_note"] = (
                f"the error_pairs rows are the paper's family K = (αI + A')C' at α = "
                f"{gramian_alpha:g}, for reference: this report's observer is the gain designed by "
                "LMI (the observer section)")
            section.claims = ([_designed_error_pair_claim(problem, ctx.observer.at(1.0))]
                              if ctx.observer is not None else [])
        else:
            section.claims = [_error_pair_claim(problem, alpha)]
        section.data = data
        section.figures = figures
        section.message = "; ".join(messages)
        sing = ", ".join(data["singular_inputs_exact"]) or "none"
        section.text = (
            f"The frozen pair (C, A + uB) loses rank exactly at u ∈ {{{sing}}}"
            + (" (never observable)" if data["never_observable"] else "")
            + ". "
            + (f"Nonlinear rank condition of the reduced model: {data['nonlinear']['summary']}. "
               if data["nonlinear"] else "")
            + (f"Along the closed loop (α = {gramian_alpha:g}) λ_min of the Gramian on windows of "
               f"length {g['window']:g} has its minimum {g['lambda_min_min']:.3g} at t = "
               f"{g['lambda_min_argmin_t_center']:.3g}." if g is not None else "")
        )
    except Exception as exc:  # a stage reports failure, never raises
        section.status = "failed"
        section.message = f"{type(exc).__name__}: {exc}"
        section.data = {"error": section.message, "traceback": traceback.format_exc(limit=5)}
    return section
