"""Report section ``"kalman_comparison"``: the constant gain against the Kalman-like observer.

The paper's conclusion asks how a stabilizing feedback couples with a *Kalman-type observer*
when the system is not uniformly observable.  This section answers it by simulation on the
report's problem and law (:mod:`designkit.analysis.observer_comparison`): the constant gain
(the drone's K' = (α, 2, 0) at several α, the best reported; another problem's LMI gain when it
has one) against the Kalman-like observer (K1)–(K2) at several θ, on the same initial states;
for the rotor also the switched Kalman-like design of Brivadis & Sacchelli.

What is certified and what is observed: the identity (K3) d/dt(ε'Sε) = −θ ε'Sε − |Cε|² holds
exactly for this system (sympy, recorded in ``data["identity_K3"]``), so ε'Sε decays at rate θ
for every input; convergence needs S bounded below, which no certificate here provides — the
fractions, times and λ_min(S) are observed.  The section gates nothing (not in
``REQUIRED_SECTIONS``) and adds no claim to the report's claim list.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from designkit.analysis.observer_comparison import drone_comparison, rotor_comparison
from designkit.observers.kalman_identity import kalman_identity
from designkit.report.context import ReportContext
from designkit.sections import SectionResult

__all__ = ["section", "comparison_figure"]

KEY = "kalman_comparison"
TITLE = "Constant gain against the Kalman-like observer (the paper's open question)"


def comparison_figure(result: dict[str, Any]) -> Any:
    """Fractions converged and median times per observer; λ_min(S) and u along one trajectory.

    Parameters
    ----------
    result : dict
        The output of :func:`~designkit.analysis.observer_comparison.drone_comparison` or
        :func:`~designkit.analysis.observer_comparison.rotor_comparison`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib  # lazy: matplotlib only when a figure is drawn

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    rows = result["rows"]
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    labels = [f"{rw['observer'].split(' (')[0].split(' K')[0]}\n{rw['parameter']}" for rw in rows]
    x = np.arange(len(rows))
    frac = [rw["fraction"] for rw in rows]
    err = np.array([[rw["fraction"] - rw["wilson_95"][0], rw["wilson_95"][1] - rw["fraction"]]
                    for rw in rows]).T
    colors = ["tab:blue" if not rw.get("kalman") else "tab:orange" for rw in rows]
    ax1.bar(x, frac, yerr=err, color=colors, capsize=3)
    ax1.set_xticks(x, labels, fontsize=6, rotation=30, ha="right")
    ax1.set_ylim(0, 1.05)
    ax1.set_ylabel("fraction converged (Wilson 95 %)")
    axt = ax1.twinx()
    axt.plot(x, [np.nan if rw["median_time"] is None else rw["median_time"] for rw in rows], "kD", ms=5)
    axt.set_ylabel("median time to target (◆)")
    tr = result.get("trace") or {}
    if tr:
        ax2.semilogy(tr["t"], tr["lambda_min_S"], "tab:orange", label=f"λ_min(S), θ = {tr['theta']:g}")
        ax2.set_xlabel("t")
        ax2.set_ylabel("λ_min(S(t))")
        ax3 = ax2.twinx()
        ax3.plot(tr["t"], tr["u"], "k-", lw=0.8, alpha=0.6, label="u(t)")
        ax3.set_ylabel("u(t)")
        ax2.set_title("one draw: λ_min(S) decays while u ≈ 0", fontsize=9)
        ax2.legend(fontsize=7, loc="lower left")
    else:
        ax2.axis("off")
    return fig


def _jsonable(result: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in result.items() if k not in ("switched",)}


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"kalman_comparison"`` (module docstring); quick mode: fewer draws, shorter horizon.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, law, quick).

    Returns
    -------
    SectionResult
        Status ``"ok"`` with the table and the figure; ``"not applicable"`` for a problem whose
        feedback coordinates are not its reduced model's states (the draws cannot be placed);
        ``"failed"`` with the error if a run raises.
    """
    problem, law, quick = ctx.problem, ctx.law, ctx.quick
    t0 = time.perf_counter()
    try:
        ident = kalman_identity(problem)
        if problem.name == "rotor":
            res = rotor_comparison(problem, n=40 if quick else 1000, bounded=True)
        elif problem.reduced is None or problem.coordinates is None:
            return SectionResult(key=KEY, title=TITLE, status="not applicable",
                                 message=f"{problem.name!r} has no reduced model to draw initial states from",
                                 data={"status": "not applicable"})
        else:
            kw: dict[str, Any] = dict(n=24, alphas=(3.0,), thetas=(0.5,), t_final=100.0) if quick else \
                dict(n=200, alphas=(0.5, 3.0, 10.0, 30.0), thetas=(0.5, 2.0), t_final=200.0)
            res = drone_comparison(problem, law, **kw)
        data = _jsonable(res)
        data["status"] = "ok"
        data["identity_K3"] = {"statement": ident.statement, "holds": ident.holds, "method":
                               "sympy: exact cancellation with this system's A + uB and with a generic A(u)"}
        data["certified"] = ["identity (K3): ε'Sε decays at rate θ for every input (exact, sympy)"
                             + ("" if ident.holds else " — FAILED")]
        data["observed"] = ["fractions converged, times to target, λ_min(S) along the loop (simulation, "
                            "on the stated set of initial states)"]
        data["elapsed_s"] = time.perf_counter() - t0
        best = res.get("best_constant")
        text = ("The same initial states simulated with the constant gain and with the Kalman-like "
                "observer (K1)–(K2), S(0) = I. " + res["set"] + ". Converged: the simulator's target "
                "event. Orange: Kalman-like; blue: constant gain"
                + (f" (best α: {best['parameter']})" if best else "") + ". "
                + (res.get("constant_note") or "")
                + " Only the identity (K3) is certified; convergence is observed.")
        return SectionResult(key=KEY, title=TITLE, data=data, figures={KEY: comparison_figure(res)},
                             status="ok" if ident.holds else "failed",
                             message="" if ident.holds else "identity (K3) did not cancel", text=text)
    except Exception as exc:  # the report stage never raises
        return SectionResult(key=KEY, title=TITLE, data={"status": "failed", "error": str(exc)},
                             status="failed", message=f"{type(exc).__name__}: {exc}")
