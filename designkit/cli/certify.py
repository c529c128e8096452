"""``designkit certify``: observer-error LMIs, local stability at P*, Lyapunov certificates.

Subcommands ``observer``, ``local``, ``lyapunov`` and ``semiglobal``
(:mod:`designkit.cli.certify_semiglobal`).  Exit status 0 when the certificate re-verifies — the
library's own verdict, printed as it is — 1 when it does not, 2 on bad input.
"""

from __future__ import annotations

from contextlib import nullcontext
from typing import Any

import numpy as np
import typer
from rich.table import Table

from designkit import observers
from designkit.cli import certify_semiglobal
from designkit.cli.common import (
    ALPHA_MAX,
    PROBLEM_HELP,
    check_number,
    console,
    print_json,
    resolve_inputs,
    user_errors,
)

certify_app = typer.Typer(name="certify", no_args_is_help=True,
                          help="Certificates: observer LMIs, local stability, Lyapunov/SOS, α₀.")

LAW_HELP = ("maillot | smooth_step | recommended (default) | paper | baseline | a registered kind | "
            "path to a law .json")


def _fmt(x: Any) -> str:
    return f"{x:.6g}" if isinstance(x, float) else str(x)


@certify_app.command("observer")
def observer(
    alpha: float = typer.Option(None, "--alpha",
                                help="The drone's observer parameter α > 0, K' = (α, 2, 0) (required "
                                     "for the drone; other problems get a gain designed by LMI)."),
    u: list[float] = typer.Option(None, "--u", help="Input(s) for the decay rate (default u_max)."),  # noqa: B008
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    synthesize: bool = typer.Option(False, "--synthesize", help="Also synthesize K by LMI (Y = PK)."),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Identity (10), the LMI decay rate at the input(s), and the ±u_max polytope dual certificate.

    ``verified`` is the library's verdict :meth:`ObserverCertificates.verify
    <designkit.certificates.observer.ObserverCertificates.verify>`: all three re-verify (the
    report's observer section uses the same one).  For a problem other than the drone the gain
    is designed by :func:`designkit.observers.design_observer` (exit 1 when none exists; the
    certificate of why is printed).

    For a problem other than the drone the JSON has the keys of
    :meth:`designkit.observers.ObserverDesign.to_dict` and ``verified``: among them
    ``gain_kind`` ("constant", "input_affine" or "none"), ``details`` (``design``: "uniform decay"
    with ``uniform_decay_rate`` β when one P decays at both bounds, else "two-stage"), ``family``
    (the gain family K(α) = K₀ + αK₁: ``K0``, ``K1``, ``P``, ``gamma0`` with γ(α) = γ₀ + 2α,
    ``alpha_default``, ``decay_rate_default``, ``Q_default``, ``structure``; null without one),
    ``family_reason`` (why there is none), ``input_affine`` (K(u) = K₀ + uK₁: ``K0``, ``K1``, ``P``,
    ``gamma``; null unless no constant gain exists) and ``verification`` (with ``family``, the
    family's own re-check); for the drone:

    JSON keys: alpha, inputs, decay_rate, spectral_abscissa, P, polytope (the ±u_max dual),
    identity_10, status, message, solve_time_s, verified, verdict, verification, gain_synthesis
    (only with --synthesize).
    """
    # lazy: the certificates import cvxpy and casadi, off `designkit --help`
    from designkit.certificates.observer import observer_certificates, synthesize_gain

    with user_errors():
        check_number("--alpha", alpha, positive=True, maximum=ALPHA_MAX)
        for ui in u or []:
            check_number("--u", ui)
        prob, _, _ = resolve_inputs(problem, with_law=False)
        s = prob.system
        if prob.name != "drone":
            if u:
                raise ValueError("--u applies to the drone's paper gain; a designed gain is "
                                 "certified at both input bounds and at u*")
            _designed_observer(prob, json_out)
            return
        if alpha is None:
            raise ValueError("--alpha is required for the drone (K' = (α, 2, 0))")
        inputs = list(u) if u else [prob.u_target]
        for ui in inputs:
            s.check_input(ui)
        certs = observer_certificates(s, alpha, inputs)
        ident, rate, poly = certs.identity, certs.decay_rate, certs.polytope
        synth = synthesize_gain(s) if synthesize else None
    verdict = certs.verify()
    vi_ok, vr, vp_ok = (verdict.details["identity_10"]["verified"], rate.verify(),
                        verdict.details["polytope"]["verified"])
    out: dict[str, Any] = {
        "alpha": alpha,
        "inputs": inputs,
        "decay_rate": rate.decay_rate,
        "spectral_abscissa": [-x for x in rate.spectral_rates],
        "P": None if rate.P is None else rate.P.tolist(),
        "polytope": {"inputs": list(poly.inputs), "feasible": poly.primal_feasible,
                     "dual_verified": vp_ok, "status": poly.status, "message": poly.message,
                     "Z": poly.to_dict()["Z"]},
        "identity_10": {"verified": vi_ok, "symmetric_part": str(ident.symmetric_part.tolist())},
        "status": rate.status,
        "message": rate.message,
        "solve_time_s": rate.solve_time_s,
        "verified": bool(verdict.verified),
        "verdict": verdict.message or "identity (10), decay rate and polytope dual re-verified",
        "verification": vr.to_dict(),
    }
    if synth is not None:
        out["gain_synthesis"] = synth.to_dict()
    if json_out:
        print_json(out)
    else:
        t = Table(title=f"Observer error ε̇ = (A + uB − KC)ε, K' = (α, 2, 0), α = {alpha:g}")
        t.add_column("certificate")
        t.add_column("result")
        t.add_column("verified")
        t.add_row("identity (10): Sym(A + uB − KC) = −α e₁₁", str(ident.symmetric_part.tolist()),
                  "yes (exact)" if vi_ok else "NO")
        t.add_row(f"decay rate at u ∈ {inputs}", f"{rate.decay_rate:.9g} (spectral bound "
                  f"{rate.upper_bound:.9g})", "yes" if vr.verified else f"NO: {vr.message}")
        t.add_row(f"common P on u ∈ {list(poly.inputs)}",
                  "infeasible (dual certificate)" if not poly.primal_feasible else "feasible",
                  "yes (exact ℚ)" if vp_ok else f"NO: {verdict.details['polytope']['message']}")
        if synth is not None:
            t.add_row("LMI gain synthesis at u_max", synth.message,
                      "yes" if synth.verify().verified else "NO")
        console.print(t)
        console.print(f"verified: {'[green]yes' if verdict.verified else '[red]no'}[/]"
                      + (f" — {verdict.message}" if verdict.message else ""))
    if not out["verified"]:
        raise typer.Exit(code=1)


def _designed_observer(prob: Any, json_out: bool) -> None:
    """``certify observer`` for a problem other than the drone: the LMI design and its check."""
    d = observers.design_observer(prob)  # cvxpy is imported on its first solve
    out = d.to_dict()
    out["verified"] = bool(d.status == "certified" and out["verification"]["verified"])
    if json_out:
        print_json(out)
    else:
        t = Table(title=f"Observer design for {prob.name}: ‖ε‖_P non-increasing on "
                        f"[{d.u_bounds[0]:g}, {d.u_bounds[1]:g}], decay at u* = {d.u_target:g}")
        t.add_column("item")
        t.add_column("result")
        t.add_row("status", d.status)

        def r(a: Any) -> str:
            return str(np.round(np.asarray(a, float), 6).tolist())

        if d.K is not None:
            t.add_row("K (constant)", r(d.K))
            t.add_row("P", r(d.P))
            t.add_row("γ", f"{d.gamma:.6g}")
            if d.details.get("design") == "uniform decay":
                t.add_row("uniform decay β (every admissible input)",
                          f"{d.details['uniform_decay_rate']:.6g}")
            t.add_row("decay rate at u*", f"{d.decay_rate:.6g}")
        if d.input_affine is not None:
            t.add_row("K(u) = K₀ + uK₁", f"K₀ = {r(d.input_affine['K0'])}, K₁ = {r(d.input_affine['K1'])}")
            t.add_row("P", r(d.input_affine["P"]))
            t.add_row("γ", f"{d.gamma:.6g}")
            t.add_row("decay rate at u*", f"{d.decay_rate:.6g}")
        if d.family is not None:
            f = d.family
            fv = (out["verification"].get("family") or {}).get("verified")
            t.add_row("family K(α) = K₀ + αK₁", f"K₀ = {r(f['K0'])}, K₁ = {r(f['K1'])}")
            t.add_row("family P, γ(α)", f"P = {r(f['P'])}, γ(α) = {f['gamma0']:.4g} + 2α")
            t.add_row("family α_default", f"{f['alpha_default']:.6g} (decay rate "
                      f"{f['decay_rate_default']:.6g} at u*; re-checked: {'yes' if fv else 'NO'})")
        elif d.status == "certified":
            t.add_row("family K(α)", f"none: {d.family_reason}")
        if d.structural is not None:
            t.add_row("structural reason", d.structural["reason"])
        if d.dual is not None:
            t.add_row("dual certificate", f"{d.dual['statement']} (verified: {out['dual_verified']})")
        ver = out["verification"]
        t.add_row("re-checked outside the solver", "yes" if ver["verified"] else f"NO {ver['message']}")
        console.print(t)
        if d.status != "certified":
            console.print(f"[bold red]no observer[/]: {d.message}")
            if d.way_out:
                console.print(f"way out: {d.way_out}")
    if not out["verified"]:
        raise typer.Exit(code=1)


@certify_app.command("local")
def local(
    law: str = typer.Option(None, "--law", help=LAW_HELP),
    alpha: float = typer.Option(None, "--alpha", help="The drone's observer parameter α > 0 of "
                                "K' = (α, 2, 0) (default 1); other problems use the gain designed "
                                "by LMI."),
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Jacobian of (8) at P*: ε-block eigenvalues, ẑ-block ±i u_max, the conclusion of Section 3.1.

    For a problem other than the drone: the coupled loop (7) at (z*, ẑ = z*) with the observer
    gain designed by LMI (:func:`designkit.certificates.local.coupled_local_stability`; exit 1
    when no observer exists or the loop is not shown stable); the JSON has the keys of
    :meth:`~designkit.certificates.local.CoupledLocalResult.to_dict` and ``law``, ``law_source``,
    ``K``.  For the drone:

    JSON keys: law, law_source, alpha, status, message, jacobian, coupling_block_zero, eps_block,
    eps_charpoly, eps_hurwitz, hurwitz_determinants, eps_eigenvalues, zhat_block, zhat_eigenvalues,
    zhat_eigenvalues_numeric, zhat_on_imaginary_axis, generic_block, generic_eigenvalues,
    gradient_at_target, gradient_method, gradient_branches, observable_at_target, u_star,
    target_P_star, conclusion, duration_s, verified, verification.
    """
    # lazy: the certificates import cvxpy and casadi, off `designkit --help`
    from designkit.certificates.local import coupled_local_stability, local_stability

    with user_errors():
        check_number("--alpha", alpha, positive=True, maximum=ALPHA_MAX)
        prob, lw, src = resolve_inputs(problem, law)
        if prob.name != "drone":
            if alpha is not None:
                raise ValueError("--alpha applies to the drone's gain family K' = (α, 2, 0); "
                                 f"{prob.name!r} uses the gain designed by LMI")
            _designed_local(prob, lw, src, json_out, coupled_local_stability)
            return
        alpha = 1.0 if alpha is None else alpha
        res = local_stability(prob, lw, alpha=alpha)
    d = res.to_dict()
    d["law_source"] = src
    if json_out:
        print_json(d)
    else:
        t = Table(title=f"Local stability at P*, law: {lw.name}, α = {alpha:g}")
        t.add_column("item")
        t.add_column("value")
        t.add_row("ε-block char. polynomial", d["eps_charpoly"])
        t.add_row("Routh–Hurwitz determinants", ", ".join(d["hurwitz_determinants"]))
        t.add_row("ε-block eigenvalues", ", ".join(f"{a:.4g}{b:+.4g}i" for a, b in d["eps_eigenvalues"]))
        t.add_row("∇u at the target", str(d["gradient_at_target"]))
        t.add_row("ẑ-block eigenvalues", ", ".join(d["zhat_eigenvalues"]))
        t.add_row("independent check", "yes" if d["verified"] else f"NO: {d['verification']['message']}")
        console.print(t)
        console.print(res.conclusion)
    if res.status != "ok" or not d["verified"]:
        raise typer.Exit(code=1)


def _designed_local(prob: Any, lw: Any, src: str, json_out: bool, coupled_local_stability: Any) -> None:
    """``certify local`` for a problem other than the drone: (7) with the designed gain."""
    d = observers.design_observer(prob)
    if d.status != "certified":
        console.print(f"[bold red]no observer[/] for {prob.name}: {d.message}")
        raise typer.Exit(code=1)
    if d.K is None:  # a certified gain K(u) = K₀ + uK₁: the loop's certificate takes a constant K
        console.print(f"[bold red]no constant gain[/] for {prob.name}: the design is a gain affine in "
                      f"the input ({d.message}); the local certificate of (7) needs a constant K")
        raise typer.Exit(code=1)
    res = coupled_local_stability(prob, lw, d.K)
    out = res.to_dict() | {"law": lw.name, "law_source": src, "K": d.K.tolist()}
    if json_out:
        print_json(out)
    else:
        t = Table(title=f"Local stability of (7) at (z*, ẑ = z*), {prob.name}, law: {lw.name}, "
                        f"designed K = {np.round(d.K.ravel(), 6).tolist()}")
        t.add_column("block")
        t.add_column("eigenvalues")
        t.add_column("Hurwitz (exact)")
        for name, b in res.blocks.items():
            if isinstance(b, dict):
                t.add_row(name, ", ".join(f"{a:.4g}{c:+.4g}i" for a, c in b["eigenvalues"]),
                          str(b["hurwitz_exact"]))
        console.print(t)
        console.print(res.message)
        console.print("independent check: " + ("yes" if out["verified"] else
                                               f"NO: {out['verification']['message']}"))
    if res.status != "ok" or not out["verified"]:
        raise typer.Exit(code=1)


@certify_app.command("lyapunov")
def lyapunov(
    law: str = typer.Option(None, "--law", help=LAW_HELP),
    degree: int = typer.Option(6, "--degree", help="Degree of V (2, 4, 6) for the SOS path."),
    rho_in: float = typer.Option(None, "--rho-in", help="Inner radius of the annulus (default r/4)."),
    rho_max: float = typer.Option(None, "--rho-max", help="Largest outer radius searched (default 4r)."),
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
) -> None:
    """Strict Lyapunov function on an annulus: V, levels, m, G (SOS, or interval cells).

    For a problem other than the drone: the law's region certificate for (9) (computed when the
    law carries none, then re-proved from scratch:
    :func:`designkit.certificates.general.law_certificate_check`); the JSON has its keys and
    ``law``, ``law_source``.  For the drone:

    JSON keys: V, levels, m, G, status, message, method, degree, rho_in, warm_start, solves,
    fallbacks, solve_time_s, law, law_source, verified, verification.
    """
    # lazy: the certificates import cvxpy and casadi, off `designkit --help`
    from designkit.certificates import general, lyapunov

    with user_errors():
        if degree not in (2, 4, 6, 8):
            raise ValueError(f"--degree must be 2, 4, 6 or 8; got {degree}")
        check_number("--rho-in", rho_in, positive=True, maximum=1e6)
        check_number("--rho-max", rho_max, positive=True, maximum=1e6)
        if rho_in is not None and rho_max is not None and not rho_in < rho_max:
            raise ValueError(f"--rho-in must be < --rho-max; got {rho_in} and {rho_max}")
        prob, lw, src = resolve_inputs(problem, law)
        if prob.name != "drone":
            with console.status("certifying the law's region", spinner="dots") if not json_out \
                    else nullcontext():
                chk = general.law_certificate_check(prob, general.with_region_certificate(prob, lw))
            out = {k: v for k, v in chk.items() if k != "steps"} | {"law": lw.name, "law_source": src}
            if json_out:
                print_json(out)
            else:
                console.print(f"{prob.name}, law {lw.name}: certificate kind {chk['kind']}")
                console.print(str((chk.get("certified_region") or {}).get("statement", "")))
                console.print(("[green]re-verified[/]: " + chk["method"]) if chk["verified"]
                              else f"[red]not verified[/]: {chk['message']}")
            if not chk["verified"]:
                raise typer.Exit(code=1)
            return
        kw = {k: v for k, v in (("rho_in", rho_in), ("rho_max", rho_max)) if v is not None}
        with console.status("certifying", spinner="dots") if not json_out else nullcontext():
            cert = lyapunov.certify_lyapunov(prob, lw, degree=degree, **kw)
        out = lyapunov.lyapunov_summary(cert)
    out["law_source"] = src
    if json_out:
        print_json(out)
    else:
        t = Table(title=f"Lyapunov certificate on an annulus — {lw.name}")
        t.add_column("key")
        t.add_column("value")
        for k in ("status", "levels", "m", "G", "solve_time_s", "verified", "method"):
            t.add_row(k, _fmt(out[k]))
        console.print(t)
        console.print(f"V = {out['V']}")
        console.print(out["message"])
        if not out["verified"]:
            console.print(f"[red]not verified[/]: {out['verification']['message']}")
    if not out["verified"]:
        raise typer.Exit(code=1)



def register(app: typer.Typer) -> None:
    """Add ``certify`` with its subcommands (``semiglobal`` included) to the main app.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    certify_semiglobal.register(certify_app)
    app.add_typer(certify_app, name="certify")
