"""``designkit simulate``: one trajectory of the output-feedback loop (7)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.table import Table

import designkit.limits as _limits
from designkit import observers
from designkit.cli.common import (
    ALPHA_MAX,
    PROBLEM_HELP,
    check_number,
    check_output_path,
    check_seed,
    console,
    err_console,
    exclusive,
    print_json,
    resolve_inputs,
    user_errors,
)
from designkit.cli.observer_options import OBSERVER_HELP, build_observer
from designkit.cli.simulate_switching import parse_gain, run_switching
from designkit.limits import parse_json, read_user_text

LAW_HELP = ("recommended (default), paper/maillot, baseline/smooth_step, a registered law kind or the "
            "path of a law .json file.")


_VECTOR_OPTIONS = ("z0", "zhat0")


def _remember(ctx: typer.Context, param: typer.CallbackParam, value: Any) -> Any:
    """Record the command-line order of --z0/--zhat0 (their further numbers arrive as extra args)."""
    if value is not None:
        ctx.meta.setdefault("designkit_vector_order", []).append(param.name)
    return value


def _states_from(first: str, extras: list[str], n: int, name: str) -> np.ndarray:
    """The states of ``--name``: a .json/.npy file ((n,) or (m, n)), "a,b,…", or n numbers."""
    flag = f"--{name}"
    if first.endswith((".json", ".npy")):
        path = Path(first)
        if not path.is_file():
            raise ValueError(f"{flag}: file not found: {first}")
        if path.stat().st_size > _limits.LIMITS.max_file_bytes:
            raise ValueError(f"{flag}: {first} is larger than max_file_bytes = "
                             f"{_limits.LIMITS.max_file_bytes}")
        try:  # data, never code: no pickles, JSON through the bounded parser
            data = np.load(path, allow_pickle=False) if first.endswith(".npy") else \
                np.array(parse_json(read_user_text(path, "initial-state file"), first), dtype=float)
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(f"{flag}: cannot read {first} as an array of numbers: {exc}") from None
        arr = np.asarray(data, dtype=float)
    elif "," in first or " " in first.strip():
        try:
            arr = np.array([float(v) for v in first.replace(",", " ").split()])
        except ValueError:
            raise ValueError(f"{flag}: {first!r} is not a list of numbers") from None
    else:
        if len(extras) < n - 1:
            raise ValueError(f"{flag} needs {n} numbers (the problem has n = {n} states); got "
                             f"{1 + len(extras)}")
        tokens = [first] + [extras.pop(0) for _ in range(n - 1)]
        try:
            arr = np.array([float(v) for v in tokens])
        except ValueError:
            raise ValueError(f"{flag}: {' '.join(tokens)!r} are not {n} numbers") from None
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ValueError(f"{flag} must give {n} numbers per state (the problem has n = {n}); got shape "
                         f"{tuple(np.asarray(arr).shape)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{flag} has non-finite entries")
    return arr


def simulate_cmd(
    ctx: typer.Context,
    alpha: float = typer.Option(
        None, "--alpha",
        help="Observer parameter α > 0 of K = (αI + A')C' (required for the drone; other problems "
             "default to the gain designed by LMI, `designkit certify observer`)."),
    x0: tuple[float, float, float] = typer.Option(
        None, "--x0", help="Initial (x, y, θ) of the drone (default: Figure 2's 3 5 π/4)."
    ),
    z0: str = typer.Option(
        None, "--z0", callback=_remember,
        help="Initial z: n numbers (as many as the problem has states), \"a,b,…\", or a .json/.npy "
             "file of one state or of several (one per row); instead of --x0.",
    ),
    zhat0: str = typer.Option(
        None, "--zhat0", callback=_remember,
        help="Initial observer state ẑ(0), given like --z0 (drone default: Figure 2's -7 5 4).",
    ),
    t_final: float = typer.Option(60.0, "--t-final", help="Horizon T."),
    law: str = typer.Option(None, "--law", help=LAW_HELP),
    problem: str = typer.Option("drone", "--problem", help=PROBLEM_HELP),
    target_tol: float = typer.Option(0.05, "--target-tol", help="Radius of the target neighbourhood."),
    eps_tol: float = typer.Option(0.05, "--eps-tol", help="Bound on ‖ε‖ in the target neighbourhood."),
    noise_sigma: float = typer.Option(0.0, "--noise-sigma", help="σ of the measurement noise on ρ²."),
    bias: float = typer.Option(0.0, "--bias", help="Constant bias on the measured ρ²."),
    seed: int = typer.Option(0, "--seed", help="Noise seed."),
    plot: str = typer.Option(None, "--plot", help="Write the figure to a PNG/SVG/PDF file (both frames "
                                                  "for the drone, the feedback coordinates otherwise; "
                                                  "every initial state of a file in one figure)."),
    method: str = typer.Option(
        "auto", "--method", help="Runge–Kutta pair: auto (DOP853 unless stiff), dop853 or dopri5."
    ),
    period: float = typer.Option(
        None, "--period", help="With --observer switching: the phase duration T > 0 (default √2/|B|)."),
    k_gain: str = typer.Option(
        None, "--k", help="With --observer switching: K of the stabilizing input u₂ = −K x̂, two numbers "
                          "\"K1,K2\" (default 2B' = 0,2)."),
    json_out: bool = typer.Option(False, "--json", help="Machine-readable output."),
    observer_kind: str = typer.Option(
        "constant", "--observer",
        help=OBSERVER_HELP[:-1] + "; switching = Brivadis & Sacchelli's switching design at an unobservable "
             "target (the 'oscillator': gain L(u) = (0, u, α), phases of length T): --period, --k, --alpha."),
    theta: float = typer.Option(1.0, "--theta", help="θ > 0 of the Kalman-like observer's Ṡ = −θS − …"),
    s0_scale: float = typer.Option(1.0, "--s0-scale", help="S(0) = s·I of the Kalman-like observer."),
    window: float = typer.Option(1.0, "--window", help="ΔT of the window Gramian (switched-kalman)."),
    gamma: float = typer.Option(10.0, "--gamma", help="Discount γ of the window Gramian (switched-kalman)."),
    t_obs: float = typer.Option(2.0, "--t-obs", help="Observation phase length (switched-kalman)."),
    t_stab: float = typer.Option(3.0, "--t-stab",
                                 help="Minimal stabilization phase length (switched-kalman)."),
    g_min: float = typer.Option(5e-4, "--g-min", help="Threshold on λ_min of the window Gramian."),
    u_obs: float = typer.Option(0.0, "--u-obs", help="Observation input (switched-kalman)."),
    feedback_gain: str = typer.Option(
        None, "--feedback-gain",
        help="k of λ(ẑ) = sat(−k'ẑ), \"k1,…,kn\" (switched-kalman; the rotor's default 1,0)."),
    unbounded: bool = typer.Option(False, "--unbounded", help="Do not saturate λ (switched-kalman)."),
) -> None:
    """Simulate (7): system (5), observer (6), feedback u(ẑ_i, ẑ_j), for any problem.

    The drone's observer is the paper's K' = (α, 2, 0); another problem's is the gain designed by
    :func:`designkit.observers.design_observer` (or the paper's family K = (αI + A')C' when
    ``--alpha`` is given, with a warning when its error pair is unstable).

    With ``--observer kalman`` the observer is the Kalman-like (K1)–(K2) of
    :class:`designkit.observers.KalmanLikeObserver`; with ``--observer switched-kalman`` the loop is
    Brivadis & Sacchelli's switched design (:mod:`designkit.observers.switched`), integrated by
    :func:`designkit.simulation.switched.simulate_switched`.

    JSON keys: status, t_final, final_z, final_zhat, max_eps (max ‖ε‖), time_to_target (null if not
    reached), n_sign_changes (of u), method, n_accepted (steps), alpha, law, problem, observer (a
    description; an object with kind and parameters with --observer kalman or switched-kalman),
    min_lambda_S (only with --observer kalman or switched-kalman: min of λ_min(S) along the run),
    phases (only with --observer switched-kalman or switching: the phases' start times t and kinds;
    with switching ``observer`` is the design: T, K, α, the gain L(u) = K₀ + uK₁),
    min_lambda_G (only with --observer switched-kalman: min of λ_min of the window Gramian where it
    was checked), plot (only with --plot), trajectories (only with several initial states from a
    file: one object of the keys above per state, in place of the per-trajectory keys), n_cycles
    (only with --observer switching), V_final (only with --observer switching: |x|² + |x̂|² at the
    end), max_abs_u (only with --observer switching).
    """
    # lazy (both): the simulator and Figure 2 import numba and matplotlib, off `designkit --help`
    # (observers.design_observer loads cvxpy on first use by itself)
    from designkit.report.sections.simulations import draw_figure2, draw_trajectories
    from designkit.simulation import (
        draw_feedback_coordinates,
        draw_switched,
        planar_frame,
        simulate,
        simulate_switched,
    )

    warn = ""
    with user_errors():
        check_output_path("--plot", plot, (".png", ".svg", ".pdf"))
        check_number("--alpha", alpha, positive=True, maximum=ALPHA_MAX)
        check_number("--t-final", t_final, positive=True)
        check_number("--target-tol", target_tol, positive=True)
        check_number("--eps-tol", eps_tol, positive=True)
        check_number("--noise-sigma", noise_sigma, nonneg=True)
        check_number("--bias", bias)
        check_seed("--seed", seed)
        for v in x0 or ():
            check_number("--x0", v)
        if method not in ("auto", "dop853", "dopri5"):
            raise ValueError(f"--method must be auto, dop853 or dopri5; got {method[:40]!r}")
        exclusive(**{"--x0": x0, "--z0": z0})
        switching = observer_kind == "switching"
        if not switching and (period is not None or k_gain is not None):
            raise ValueError("--period and --k apply only with --observer switching")
        check_number("--period", period, positive=True)
        if switching:  # Brivadis & Sacchelli's switching design: its inputs are the design's, no --law
            if law is not None:
                raise ValueError("--law does not apply to --observer switching (its inputs are the design's)")
            prob, lw, _ = resolve_inputs(problem, None, with_law=False)
        else:
            # the law: --law, or the affine λ of --feedback-gain (the rotor's default) for the Kalman-like
            # kinds, or none for switched-kalman (its λ is the design's)
            prob, lw, _ = resolve_inputs(problem, law,
                                         with_law=observer_kind == "constant" or law is not None)
            choice = build_observer(prob, observer_kind, theta=theta, s0_scale=s0_scale, window=window,
                                    gamma=gamma, t_obs=t_obs, t_stab=t_stab, g_min=g_min, u_obs=u_obs,
                                    feedback_gain=feedback_gain, unbounded=unbounded)
            if lw is None and choice.kind == "kalman":
                lw = choice.law if choice.law is not None else resolve_inputs(problem, None)[1]
            elif choice.kind != "constant" and lw is not None and choice.law is not None:
                raise ValueError("give either --law or --feedback-gain, not both")
        n = prob.system.n
        extras = list(ctx.args)
        given: dict[str, np.ndarray] = {}
        singles = [nm for nm in ctx.meta.get("designkit_vector_order", [])
                   if not ({"z0": z0, "zhat0": zhat0}[nm].endswith((".json", ".npy"))
                           or "," in {"z0": z0, "zhat0": zhat0}[nm]
                           or " " in {"z0": z0, "zhat0": zhat0}[nm].strip())]
        if len(extras) != (n - 1) * len(singles):
            raise ValueError(f"{' and '.join('--' + nm for nm in singles) or 'the options'} take {n} "
                             f"numbers each for {prob.name!r} (n = {n}); got "
                             f"{len(singles) + len(extras)} numbers in all")
        for nm in ctx.meta.get("designkit_vector_order", []):
            given[nm] = _states_from({"z0": z0, "zhat0": zhat0}[nm], extras, n, nm)
        if extras:
            raise ValueError(f"unexpected argument(s) {' '.join(extras)!r} (--z0 and --zhat0 take "
                             f"{n} numbers each for {prob.name})")
        if switching:
            if x0 is not None:
                raise ValueError("--observer switching takes --z0 (x₁, x₂, y), not --x0")
            run_switching(prob, alpha=alpha, period=period, k=parse_gain(k_gain), z0=given.get("z0"),
                          zhat0=given.get("zhat0"), t_final=t_final, method=method, json_out=json_out)
            return
        is_drone = prob.name == "drone"
        if "zhat0" not in given:
            if not is_drone:
                raise ValueError(f"--zhat0 is required for {prob.name!r} ({n} numbers)")
            given["zhat0"] = np.array([[-7.0, 5.0, 4.0]])
        if "z0" not in given and x0 is None and not is_drone and planar_frame(prob) is None:
            raise ValueError(f"--z0 is required for {prob.name!r} ({n} numbers; it has no planar "
                             "frame (x, y, θ) for --x0)")
        starts = given.get("z0")
        m = 1 if starts is None else starts.shape[0]
        zh_all = given["zhat0"]
        if zh_all.shape[0] not in (1, m):
            raise ValueError(f"--zhat0 gives {zh_all.shape[0]} states for {m} initial states")
        gain: dict[str, Any] = {}
        observer_note = f"K = (αI + A')C', α = {alpha:g}" if alpha is not None else ""
        if choice.kind != "constant":
            if alpha is not None:
                raise ValueError(f"--alpha belongs to the constant gain; --observer {choice.kind} has none")
            gain = {"observer": choice.observer}
            observer_note = f"{choice.kind} (θ = {theta:g}, S(0) = {s0_scale:g} I)"
        elif is_drone:
            if alpha is None:
                raise ValueError("--alpha is required for the drone (K' = (α, 2, 0))")
        elif alpha is None:
            with console.status("designing the observer gain by LMI", spinner="dots"):
                d = observers.design_observer(prob)
            if d.status != "certified":
                console.print(f"[bold red]no observer[/] for {prob.name}: {d.message}")
                if d.way_out:
                    console.print(f"way out: {d.way_out}")
                console.print("(give --alpha to simulate the paper's gain K = (αI + A')C' anyway)")
                raise typer.Exit(code=1)
            if d.K is None:  # a certified gain K(u) = K₀ + uK₁ (d.gain_kind "input_affine")
                console.print(f"[bold red]not simulated[/] for {prob.name}: the design is a gain "
                              f"{d.gain_kind!r} K(u) = K₀ + uK₁ ({d.message}); `designkit simulate` "
                              "runs constant gains: use --observer kalman, or --alpha for the "
                              "paper's gain")
                raise typer.Exit(code=1)
            gain = {"K": d.K}
            observer_note = f"K designed by LMI, decay rate {d.decay_rate:.4g} at u*"
        else:
            obs = observers.ConstantGainObserver.paper(prob.system)
            worst = max(float(np.max(np.linalg.eigvals(obs.error_matrix(u, alpha)).real))
                        for u in (prob.system.u_min, prob.system.u_max))
            if worst > 0:
                warn = (f"warning: the error pair A + uB − KC of K = (αI + A')C' is unstable at an "
                        f"input bound (max Re λ = {worst:+.3g}): ẑ need not converge")
        kw: dict[str, Any] = dict(
            t_final=t_final,
            target_tol=target_tol,
            eps_tol=eps_tol,
            noise_sigma=noise_sigma,
            bias=bias,
            seed=seed,
            method=method,
            **gain,
        )
        a = None if gain else alpha
        msg = "simulating (the first run compiles the kernel; it is cached)"
        trs = []
        if choice.kind == "switched-kalman":
            _switched(prob, choice, starts, zh_all, m, t_final, plot, json_out, simulate_switched,
                      draw_switched)
            return
        with console.status(msg, spinner="dots"):
            for k in range(m):
                zh = [float(v) for v in zh_all[min(k, zh_all.shape[0] - 1)]]
                if starts is not None:
                    trs.append(simulate(prob, lw, a, z0=[float(v) for v in starts[k]], zhat0=zh, **kw))
                else:
                    trs.append(simulate(prob, lw, a, x0=x0 or (3.0, 5.0, math.pi / 4), zhat0=zh, **kw))
    if warn:
        err_console.print(warn)
    tr = trs[0]

    def _one(t_: Any) -> dict[str, Any]:
        d_ = t_.to_dict()
        if t_.S is not None:
            d_["min_lambda_S"] = float(np.min(np.linalg.eigvalsh(t_.S)[:, 0]))
        return d_

    out = _one(tr) if m == 1 else {"trajectories": [_one(t_) for t_ in trs]}
    out["law"] = lw.name
    out["problem"] = prob.name
    out["observer"] = observer_note if choice.kind == "constant" else choice.to_dict()
    if plot is not None:
        if planar_frame(prob) is not None and alpha is not None:
            fig = draw_figure2([tr], prob, (alpha,))
        elif m > 1:  # every initial state of the file, in the feedback coordinates
            fig = draw_trajectories(prob, [t_.t for t_ in trs], [t_.z for t_ in trs],
                                    [t_.zhat for t_ in trs], [t_.u for t_ in trs],
                                    title=f"{m} trajectories of (7)")
        else:
            fig = draw_feedback_coordinates(tr, prob)
        fig.savefig(plot, dpi=120)
        out["plot"] = str(plot)
    if json_out:
        print_json(out)
        return
    fmt = lambda v: "[" + ", ".join(f"{x:.6g}" for x in v) + "]"  # noqa: E731
    for k, tr in enumerate(trs):
        d_ = tr.to_dict()
        title = f"(7), {observer_note}, {lw.name}, {prob.name}" + (f" — start {k + 1}/{m}" if m > 1 else "")
        t = Table(title=title)
        t.add_column("quantity")
        t.add_column("value")
        t.add_row("status", d_["status"])
        t.add_row("t_final", f"{d_['t_final']:g}")
        t.add_row("final z", fmt(d_["final_z"]))
        t.add_row("final ẑ", fmt(d_["final_zhat"]))
        t.add_row("max ‖ε‖", f"{d_['max_eps']:.6g}")
        ttt = d_["time_to_target"]
        t.add_row("time to target", "not reached" if ttt is None else f"{ttt:.6g}")
        t.add_row("sign changes of u", str(d_["n_sign_changes"]))
        t.add_row("accepted steps", f"{d_['n_accepted']} ({tr.method})")
        if tr.S is not None:
            t.add_row("min λ_min(S)", f"{float(np.min(np.linalg.eigvalsh(tr.S)[:, 0])):.4g}")
        if tr.x is not None:
            t.add_row("final (x, y, θ)", fmt([tr.x[-1], tr.y[-1], tr.theta[-1]]))
        console.print(t)
    if plot is not None:
        err_console.print(f"figure written to {plot}")


def _switched(prob: Any, choice: Any, starts: np.ndarray | None, zh_all: np.ndarray, m: int, t_final: float,
              plot: str | None, json_out: bool, simulate_switched: Any, draw_switched: Any) -> None:
    """``designkit simulate --observer switched-kalman``: run, print or write JSON, plot (the two
    functions come from the command's lazy import of designkit.simulation)."""
    design = choice.design
    with user_errors():
        if starts is None:
            raise ValueError(f"--z0 is required with --observer switched-kalman ({prob.system.n} numbers)")
        zh = np.repeat(zh_all, m, axis=0) if zh_all.shape[0] == 1 else zh_all
        with console.status("simulating the switched design (numba compiles it on first use)",
                            spinner="dots"):
            res = simulate_switched(design, starts, zh, t_final, sample_every=10)
    sm = res.samples
    recs = []
    for k in range(m):
        eps = sm["zhat"][k] - sm["z"][k]
        ttt = float(res.time_to_target[k])
        recs.append({
            "status": str(res.status[k]), "t_final": float(res.t_final), "final_z": res.final_z[k].tolist(),
            "final_zhat": res.final_zhat[k].tolist(),
            "max_eps": float(np.nanmax(np.linalg.norm(eps, axis=1))),
            "time_to_target": None if not math.isfinite(ttt) else ttt,
            "n_sign_changes": int(np.sum(np.diff(np.sign(sm["u"][k][np.isfinite(sm["u"][k])])) != 0)),
            "method": f"rk4, h = {res.h:g}", "n_accepted": int(round(res.t_final / res.h)), "alpha": None,
            "min_lambda_S": float(res.min_lambda_S[k]), "min_lambda_G": float(res.min_lambda_G[k])
            if math.isfinite(res.min_lambda_G[k]) else None, "phases": res.phases_dict(k)})
    out: dict[str, Any] = recs[0] if m == 1 else {"trajectories": recs}
    lo, hi = design.u_bounds
    out["law"] = (f"sat({design.u_offset:g} − k'ẑ), k = {design.gain.tolist()}"
                  + ("" if math.isinf(hi) else f", u ∈ [{lo:g}, {hi:g}]"))
    out["problem"] = prob.name
    out["observer"] = choice.to_dict()
    if plot is not None:
        fig = draw_switched(res, design.g_min, title=f"switched Kalman-like design, {prob.name}")
        fig.savefig(plot, dpi=120)
        out["plot"] = str(plot)
    if json_out:
        print_json(out)
        return
    fmt = lambda v: "[" + ", ".join(f"{x:.6g}" for x in v) + "]"  # noqa: E731
    for k, d_ in enumerate(recs):
        t = Table(title=f"switched Kalman-like design, {prob.name}"
                  + (f" — start {k + 1}/{m}" if m > 1 else ""))
        t.add_column("quantity")
        t.add_column("value")
        t.add_row("status", d_["status"])
        t.add_row("final z", fmt(d_["final_z"]))
        t.add_row("final ẑ", fmt(d_["final_zhat"]))
        ttt = d_["time_to_target"]
        t.add_row("time to target", "not reached" if ttt is None else f"{ttt:.6g}")
        t.add_row("min λ_min(S)", f"{d_['min_lambda_S']:.4g}")
        t.add_row("phases", ", ".join(f"{p_['kind'][:3]}@{p_['t']:g}" for p_ in d_["phases"][:12])
                  + (" …" if len(d_["phases"]) > 12 else ""))
        t.add_row("integrator", d_["method"])
        console.print(t)
    if plot is not None:
        err_console.print(f"figure written to {plot}")


def register(app: typer.Typer) -> None:
    """Add this command to the ``designkit`` application.

    Parameters
    ----------
    app : typer.Typer
        The ``designkit`` application.
    """
    # extra args: the 2nd … nth numbers of --z0 / --zhat0 (n depends on the problem)
    app.command("simulate", context_settings={"allow_extra_args": True,
                                              "ignore_unknown_options": True})(simulate_cmd)
