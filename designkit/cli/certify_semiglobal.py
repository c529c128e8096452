"""``designkit certify semiglobal``: the certified α₀ of Theorem 2 for a bounded set B."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from typing import Any

import typer
from rich.table import Table

from designkit import observers
from designkit.cli.common import (
    PROBLEM_HELP,
    check_number,
    console,
    exclusive,
    print_json,
    resolve_inputs,
    user_errors,
)


def semiglobal(
    psi: float = typer.Option(..., "--psi", help="ψ ≥ ‖ẑ(0) − z(0)‖ on B."),
    level: float = typer.Option(..., "--level", help="c: D_k contains the disc x̄² + ȳ² ≤ c "
                                "(D_k = {W ≤ c(1 + h⁺)} for the constructed W)."),
    outer_level: float = typer.Option(None, "--outer-level", help="Level c_out of D_{k+1} in W "
                                      "units of the paper's chain (then both bounds use its W; "
                                      "default: ratio c_out/c_in optimized for α₀)."),
    outer_ratio: float = typer.Option(None, "--outer-ratio", help="Fixed ratio c_out/c_in (both "
                                      "bounds; default: the paper's chain optimizes it, the "
                                      "dissipation bound takes 2)."),
    law: str = typer.Option(None, "--law", help="recommended (default), paper, baseline, a kind or "
                            "a law .json file."),
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    quick: bool = typer.Option(False, "--quick", help="Coarser cells (faster, larger α₀)."),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
    scheduler: str = typer.Option(None, "--scheduler", help="Address tcp://HOST:PORT of a Dask "
                                  "scheduler: the interval cells' refinement levels are evaluated "
                                  "there in batches (the same certificate; needs the [distributed] "
                                  "extra)."),
) -> None:
    """Certify α₀: for α ≥ α₀ every solution of (7) from B stays bounded (Section 3.3).

    Two proofs: the dissipation bound (identity (10) + band crossing, ``alpha_0``, with its own
    W, ``levels`` and ``guarantee``) and the paper's Lemma 1 chain (``alpha_0_paper``; R, τ, m, G,
    dist are its ingredients).  Exit 1 unless both certificates verify.  For a problem other than
    the drone the observer is designed by LMI: when the design has a gain family
    K(α) = K₀ + αK₁ to which Theorem 2 applies, α₀ is Lemma 1's chain in the family's P-norm
    (ψ ≥ ‖ẑ(0) − z(0)‖_P; JSON: the keys above with ``alpha_0`` = ``alpha_0_paper`` the P-norm
    chain's, ``pnorm`` (μ, c, the injection, P, checks), ``family`` (K₀, K₁, γ₀, alpha_default),
    ``dissipation`` null: the dissipation bound is the drone's identity (10)); otherwise the reason
    is printed (JSON: status "not applicable", message, verified false, law, law_source) and the
    exit status is 1.

    JSON keys: alpha_0, alpha_0_paper, psi, level, levels, m, G, R, dist, tau, V, guarantee,
    ingredients (method and tolerance of each number), status, message, law, law_source, verified,
    verification, paper (the Lemma 1 chain's alpha_0, levels, V, guarantee, verification),
    dissipation (phi, bands, kappa_max, …), improvement (alpha_0_paper / alpha_0), cell_tasks
    (only with --scheduler: the cell batches the cluster evaluated).
    """
    # lazy: the certificates import cvxpy and casadi, off `designkit --help`
    from designkit.certificates import dissipation, general, semiglobal

    with user_errors():
        check_number("--psi", psi, positive=True)
        check_number("--level", level, positive=True)
        check_number("--outer-level", outer_level, positive=True)
        check_number("--outer-ratio", outer_ratio, positive=True, minimum=1.0 + 1e-12)
        exclusive(**{"--outer-level": outer_level, "--outer-ratio": outer_ratio})
        if outer_level is not None and not outer_level > level:
            raise ValueError(f"--outer-level must be > --level; got {outer_level} and {level}")
        prob, lw, src = resolve_inputs(problem, law)
        if prob.name != "drone":
            d = observers.design_observer(prob)
            fam = d.family if d.status == "certified" else None
            if fam is not None:
                fobs = d.family_observer(prob.system)
                app_ = general.theorem2_applicability(prob, fobs, fam["P"], gamma0=float(fam["gamma0"]))
                if app_["applies"]:
                    _family_chain(semiglobal, prob, lw, src, fobs, fam, psi=psi, level=level,
                                  outer_level=outer_level, outer_ratio=outer_ratio, quick=quick,
                                  json_out=json_out)
                    return
            else:
                obs = None if d.K is None else observers.ConstantGainObserver.fixed(prob.system, d.K)
                app_ = general.theorem2_applicability(prob, obs, d.P, family_reason=d.family_reason)
            if json_out:
                print_json({"status": "not applicable", "message": app_["reason"], "verified": False,
                            "law": lw.name, "law_source": src})
            else:
                console.print(f"{prob.name}: Theorem 2's α₀ is {app_['reason']}")
            raise typer.Exit(code=1)
        distributed = _cells_on_cluster(scheduler) if scheduler is not None else nullcontext(None)
    with user_errors(), distributed as ex:
        with console.status("certifying the strict Lyapunov functions by interval cells",
                            spinner="dots") if not json_out else nullcontext():
            sg = semiglobal.semiglobal_certificate(prob, lw, psi=psi, level=level,
                                                   outer_level=outer_level,
                                                   outer_ratio=outer_ratio, quick=quick)
            v = sg.verify()
            if outer_level is not None:
                dc = dissipation.dissipation_certificate(prob, lw, psi=psi, level=level,
                                                         lyapunov=sg.lyapunov, quick=quick)
            else:
                dc = dissipation.dissipation_certificate(
                    prob, lw, psi=psi, level=level, quick=quick,
                    outer_ratio=2.0 if outer_ratio is None else outer_ratio)
            vd = dc.verify()
    d = sg.to_dict(v)
    dd = dc.to_dict(vd)
    ok = sg.status == "ok" and v.verified and dc.status == "ok" and vd.verified
    out = {"alpha_0": dc.alpha_0, "alpha_0_paper": sg.alpha_0, "R": sg.R, "tau": sg.tau, "m": sg.m,
           "G": sg.G, "levels": list(dc.levels), "psi": sg.psi, "verified": bool(ok),
           "level": level, "dist": sg.dist, "status": "ok" if sg.status == dc.status == "ok" else
           "failed", "message": "; ".join(m for m in (dc.message, sg.message) if m),
           "law": lw.name, "law_source": src, "V": str(dc.lyapunov.V), "guarantee": dc.guarantee,
           "ingredients": {**sg.ingredients, "alpha_0_paper": sg.ingredients.get("alpha_0", {}),
                           "alpha_0": {"value": dc.alpha_0, "method": dd["method"],
                                       "tolerance": "upper bound: Φ rounded down, α₀ up (+1e−9)"}},
           "verification": vd.to_dict(),
           "paper": {"alpha_0": sg.alpha_0, "levels": list(sg.levels), "V": d["V"],
                     "guarantee": sg.guarantee, "verified": v.verified,
                     "verification": v.to_dict()},
           "dissipation": {k: dd[k] for k in ("phi", "bands", "kappa_max", "n_annulus_leaves",
                                              "status", "message", "method", "verified", "data")},
           "improvement": (sg.alpha_0 / dc.alpha_0) if dc.alpha_0 > 0 else None}
    if ex is not None:
        out["cell_tasks"] = ex.n_tasks
    if json_out:
        print_json(out)
    else:
        t = Table(title=f"Theorem 2, Section 3.3 — {lw.name}")
        t.add_column("quantity")
        t.add_column("value")
        t.add_column("method")
        for k in ("m", "G", "R", "dist", "tau"):
            ing = sg.ingredients.get(k, {})
            t.add_row(k, f"{getattr(sg, k):.6g}", str(ing.get("method", "")))
        t.add_row("alpha_0_paper", f"{sg.alpha_0:.6g}", "Lemma 1 chain (the paper's proof)")
        t.add_row("Φ", f"{dc.phi:.6g}", "Σ δ_j/κ_j over the bands of the dissipation bound")
        t.add_row("alpha_0", f"{dc.alpha_0:.6g}", "ψ²/(2Φ): dissipation (10) + band crossing")
        console.print(t)
        console.print(f"dissipation bound: W = {dd['data'].get('family')} W, levels (c_in, c_out) "
                      f"= {dc.levels}; paper's chain: levels {sg.levels}")
        console.print(f"verified: {'[green]yes' if ok else '[red]no'}[/] — dissipation: "
                      f"{vd.message}; paper's chain: {v.message}")
        console.print(dc.guarantee if dc.status == "ok" else f"[red]{dc.status}[/]: {dc.message}")
    if not ok:
        raise typer.Exit(code=1)


def _family_chain(semiglobal: Any, prob: Any, lw: Any, src: str, fobs: Any, fam: dict[str, Any], *,
                  psi: float, level: float, outer_level: float | None, outer_ratio: float | None,
                  quick: bool, json_out: bool) -> None:
    """The P-norm Lemma 1 chain for a designed family (``semiglobal``: the module, imported lazily
    by the command); prints it, exit 1 unless it verifies."""
    with console.status("certifying the strict Lyapunov function by interval cells",
                        spinner="dots") if not json_out else nullcontext():
        sg = semiglobal.semiglobal_certificate(prob, lw, psi=psi, level=level, outer_level=outer_level,
                                               outer_ratio=outer_ratio, quick=quick, observer=fobs,
                                               P=fam["P"], gamma0=float(fam["gamma0"]))
        v = sg.verify()
    d = sg.to_dict(v)
    ok = sg.status == "ok" and v.verified
    out = {"alpha_0": sg.alpha_0, "alpha_0_paper": sg.alpha_0, "R": sg.R, "tau": sg.tau, "m": sg.m,
           "G": sg.G, "levels": list(sg.levels), "psi": sg.psi, "verified": bool(ok), "level": level,
           "dist": sg.dist, "status": sg.status, "message": sg.message, "law": lw.name,
           "law_source": src, "V": d["V"], "guarantee": sg.guarantee, "ingredients": sg.ingredients,
           "verification": v.to_dict(), "pnorm": d.get("pnorm"),
           "family": {"K0": fobs.K0.tolist(), "K1": fobs.K1.tolist(), "gamma0": float(fam["gamma0"]),
                      "alpha_default": float(fam["alpha_default"])},
           "paper": {"alpha_0": sg.alpha_0, "levels": list(sg.levels), "V": d["V"],
                     "guarantee": sg.guarantee, "verified": v.verified, "verification": v.to_dict()},
           "dissipation": None, "improvement": None}
    if json_out:
        print_json(out)
    else:
        t = Table(title=f"Theorem 2, Section 3.3 in ‖·‖_P — {prob.name}, {lw.name}")
        t.add_column("quantity")
        t.add_column("value")
        for k in ("m", "G", "R", "dist", "tau"):
            t.add_row(k, f"{getattr(sg, k):.6g}")
        t.add_row("mu", f"{sg.mu:.6g}")
        t.add_row("c", f"{sg.c1:.6g}")
        t.add_row("k_eff", f"{sg.k1:.6g}")
        t.add_row("alpha_0", f"{sg.alpha_0:.6g}")
        console.print(t)
        console.print(f"verified: {'[green]yes' if ok else '[red]no'}[/] — {v.message}")
        console.print(sg.guarantee if sg.status == "ok" else f"[red]{sg.status}[/]: {sg.message}")
    if not ok:
        raise typer.Exit(code=1)


#: cells per Dask task with --scheduler: ≈ 0.15 s of interval arithmetic at ≈ 0.3 ms a cell (the
#: drone's W), ≫ the ≈ 2 ms a task costs the scheduler
CELL_BATCH = 512


@contextmanager
def _cells_on_cluster(scheduler: str) -> Iterator[Any]:
    """A Dask client of ``scheduler`` whose executor every cell certificate in the block uses."""
    # lazy: dask and distributed are the optional [distributed] extra, off `designkit --help`
    from designkit.analysis.sweep_cells import cells_on_cluster

    with cells_on_cluster(scheduler, CELL_BATCH) as ex:
        yield ex


def register(certify_app: typer.Typer) -> None:
    """Add the ``semiglobal`` subcommand to the ``certify`` sub-app.

    Parameters
    ----------
    certify_app : typer.Typer
        The ``certify`` sub-application.
    """
    certify_app.command("semiglobal")(semiglobal)
