"""Report section ``"feedback"``: the law λ of (9), its bound check, GAS evidence, evaluation, a figure.

This section sits above the simulator on purpose: its evaluation and its figure run the feedback
system (9) through :mod:`designkit.simulation`, which itself imports :mod:`designkit.feedback`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from designkit.analysis.law_evaluation import evaluate_law, evaluation_states
from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import FeedbackLaw
from designkit.feedback.recommended import shipped_law_data
from designkit.report.context import ReportContext
from designkit.report.sections import feedback_general
from designkit.sections import SectionResult
from designkit.simulation import simulate_feedback_batch
from designkit.systems import Problem

__all__ = ["section", "law_formula"]

_FORMULAS = {
    "maillot": ("u = u_max on x̄ ≥ 0; u = a on x̄ ≤ −ε; u = a + (u_max − a)/(1 + exp(1/(x̄+ε) + 1/x̄)) "
                "on −ε < x̄ < 0 (the paper's reference [18])"),
    "smooth_step": "u = u_max (1 − 2 t^k/(1 + t^k)), t = max(0, −x̄/(w r))",
    "structured": ("u = u_max (1 − 2T/(1 + T)), T = m³N/D, m = max(0, −X), X = x̄/r, Y = ȳ/r, "
                   "N = e^{a0} + (a1 + a2 Y + a3 m)², "
                   "D = e^{b0} + e^{b1}(X² + Y²) + m³(e^{b2} + (b3 + b4 Y + b5 m)²)"),
}

_HONEST_NOTES = {
    "maillot": ("The paper's law is C^∞ but infinitely flat at x̄ = 0: u_max − u vanishes to all orders "
                "there, so V̇ = 2x̄(1 − r u) is tiny near the target and simulations converge very "
                "slowly to it: in benchmarks/feedback.py none of 200 states (uniform in [−10r, 10r]²) "
                "enters ‖(x̃, ỹ) − (0, −r)‖ < 0.05 r within t = 3000 (median final distance 0.093 r at "
                "u_max = 1)."),
    "smooth_step": ("u_max − u = O(|x̄|^k) at x̄ = 0, so V decreases like ρ^{k+1} near the target: "
                    "convergence there is algebraic and slow."),
    "structured": ("As for every smooth law, ∇u = 0 at the target and the linearization of (9) there "
                   "is the rotation with eigenvalues ±i u_max: convergence is algebraic, not "
                   "exponential; the synthesized shape makes it fast down to the 0.05 r neighbourhood."),
}


def law_formula(law: FeedbackLaw) -> str:
    """The law's formula in the paper's notation (x̄ = x̃, ȳ = ỹ + r).

    Parameters
    ----------
    law : FeedbackLaw
        The law.

    Returns
    -------
    str
        The formula of a known kind, else the law's sympy expression, else its name.
    """
    return _FORMULAS.get(law.kind, str(law.sympy()) if law.sympy_fn is not None else law.name)


def _figure(problem: Problem, law: FeedbackLaw, quick: bool) -> Any:
    """u/u_max over the plane with five trajectories of (9) from the simulator."""
    from matplotlib.figure import Figure  # lazy: matplotlib only when a figure is drawn

    r = problem.r
    tx, ty = problem.feedback_target
    L = 6.0 * r
    g = np.linspace(-L, L, 121 if quick else 241)
    Xg, Yg = np.meshgrid(tx + g, ty + g)
    U = law(Xg, Yg)
    fig = Figure(figsize=(6.4, 5.2))
    ax = fig.add_subplot(1, 1, 1)
    cs = ax.contourf(Xg, Yg, U / law.u_max, levels=np.linspace(-1, 1, 21), cmap="coolwarm")
    fig.colorbar(cs, ax=ax, label="u / u_max")
    starts = np.array([[-5, 4], [4, 5], [5, -5], [-5, -5], [0.5, 3]], float) * r
    t_f = 40.0 * r
    t_eval = np.linspace(0, t_f, 800)
    res = simulate_feedback_batch(problem, law, starts, t_final=t_f, t_eval=t_eval,
                                  stop_on_target=False, engine="numpy" if quick else "auto")
    idx = list(problem.feedback_indices)
    paths = [res.samples_z[i][:, idx] for i in range(len(starts))]
    for pth in paths:
        ax.plot(pth[:, 0], pth[:, 1], "k-", lw=0.9)
        ax.plot(pth[0, 0], pth[0, 1], "ko", ms=3)
    ax.plot([tx], [ty], "y*", ms=12, label="target (0, −r)")
    ax.axvline(tx, color="k", lw=0.5, ls=":")
    ax.set_xlim(tx - L, tx + L)
    ax.set_ylim(ty - L, ty + L)
    ax.set_xlabel("x̃")
    ax.set_ylabel("ỹ")
    ax.set_title(f"{law.name}: u over the plane, trajectories of (9)", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"feedback"``: formula, parameters, smoothness, bound check, GAS evidence, evaluation.

    The law is ``ctx.law`` (the report resolves ``--law``; its default is
    :func:`designkit.feedback.recommended_law`).  The evaluation uses the issue's evaluation set
    (200 states, seed 0, horizon 3000) or, with ``ctx.quick``, 20 states and horizon 200.  α is
    not used (state feedback (9)).

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, quick).

    Returns
    -------
    SectionResult
        Key ``"feedback"``; status ``"failed"`` with the message when the bound check or the GAS
        certificate fails or a computation raises.
    """
    if ctx.is_designed:  # another problem than the drone
        return feedback_general.section(ctx)
    problem, law, quick = ctx.problem, ctx.law, ctx.quick
    title = "Feedback law for (9)"
    try:
        chk = law.check()
        stored = law.certificate or {}
        cert = stored if stored.get("ok") else half_plane_gas_certificate(problem, law)
        data: dict[str, Any] = {
            "law": law.to_dict() | {"certificate": None},
            "name": law.name,
            "formula": law_formula(law),
            "parameters": law.params,
            "smoothness": "C^inf" if math.isinf(law.smoothness) else f"C^{int(law.smoothness)}",
            "u_max": law.u_max,
            "bound_check": chk.to_dict(),
            "gas": cert,
            "notes": _HONEST_NOTES.get(law.kind, ""),
        }
        if law.kind == "structured" and "synthesis" not in data:
            shipped = shipped_law_data()
            if list(shipped["params"]["theta"]) == list(law.params["theta"]):
                data["synthesis"] = shipped.get("synthesis")
        n, hor = (20, 200.0) if quick else (200, 3000.0)
        # DOPRI5: the report's batches are small (DOPRI5 runs this one in < 0.5 s) and the
        # figures' sampled runs compile DOPRI5 kernels anyway, so a cold report compiles one kernel
        # per loop, not two (DOP853's ≈ 15–20 s more: cold report 98.6 s with it, ≈ 51 s without)
        ev = evaluate_law(problem, law, evaluation_states(problem, n=n), horizon=hor,
                          simulator_engine="numpy" if quick else "auto", method="dopri5")
        data["evaluation"] = ev.to_dict() | {"states": f"{n} uniform in [−10r, 10r]², seed 0"}
        figs = {"feedback_law": _figure(problem, law, quick)}
        status = "ok" if chk.ok and cert.get("ok") else "failed"
        msg = "" if status == "ok" else "; ".join(list(chk.messages) + [str(cert.get("message", ""))])
        text = (f"{law.name}: {law_formula(law)}. Bounded by |u| ≤ u_max (checked on "
                f"{chk.n_points} points), u(target) = u_max; GAS: {cert.get('message', '')}. "
                f"{_HONEST_NOTES.get(law.kind, '')}")
        return SectionResult(key="feedback", title=title, data=data, figures=figs, status=status,
                             message=msg, text=text)
    except Exception as exc:  # the report must not crash on one stage
        return SectionResult(key="feedback", title=title, status="failed",
                             message=f"{type(exc).__name__}: {exc}")
