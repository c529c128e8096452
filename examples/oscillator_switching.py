"""Stabilization at an unobservable target by switching (Brivadis & Sacchelli), on the oscillator.

ẋ = J x + (0, 1) u, y = ‖x‖²/2, embedded as z = (x₁, x₂, y); the target x = 0 (u = 0) is
unobservable (det 𝒪 = u²).  The design: the observer gain L(u) = (0, u, α), α = 1 (‖ε‖ never
increases, certified exactly), T = √2, observation input u₁ = (‖x‖ + ‖x̂‖)/√2, stabilization input
u₂ = −K x̂ with K = (0, 2), ẑ₃ reset to y at each observation phase.

    python examples/oscillator_switching.py [OUTDIR] [--cycles 1000] [--random 256] [--quick]

Prints (JSON) and draws (OUTDIR/oscillator_*.png):

1. the study of :func:`designkit.simulation.switching.switching_study`: the authors' state
   x(0) = (1, 0), x̂(0) = (√2/2, √2/2) over 1000 cycles with the fitted decay of the upper
   envelope of ‖x‖² + ‖x̂‖², and a random set (x(0), x̂(0) uniform in the unit disc);
2. the authors' published script as it is written (its stabilization phase corrects x̂ with the
   observation input u₁ but propagates the error with u₂, so its x = x̂ − ε is not the plant),
   integrated by scipy, against the plant driven by the applied input (designkit's loop);
3. the same design, not re-tuned, on other problems with an unobservable target: a damped
   oscillator, a faster one (ω = 2, also ``examples/oscillator_fast.toml``), an input along (1, 1)
   (``examples/oscillator_tilted_input.toml``), an anti-damped one (no dissipative gain of this
   form: the exact check says so), from the authors' state.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from designkit.problems.oscillator import norm_output_problem, oscillator
from designkit.report.sections.switching import draw_switching_figures
from designkit.simulation.switching import (
    SwitchingDesign,
    envelope_decay,
    simulate_switching,
    switching_study,
)

A = np.array([[0.0, 1.0], [-1.0, 0.0]])
B = np.array([0.0, 1.0])


def authors_script(n_cycles: int, faithful: bool, T: float = math.sqrt(2.0), K=(0.0, 2.0),
                   alpha: float = 1.0):
    """The MATLAB script's equations (state x̂, ẑ₃, ε, ε₃), by scipy DOP853 (rtol 1e-10).

    ``faithful``: the stabilization phase corrects x̂ with u₁ (as published); otherwise with the
    applied u₂ (then x = x̂ − ε is the plant driven by u₂).  Returns per-cycle maxima of
    ‖x‖² + ‖x̂‖² and ‖ε‖ at the cycle ends.
    """
    K = np.asarray(K)
    a = math.sqrt(2.0) / 2.0
    x0 = np.array([1.0, 0.0])
    xh0 = np.array([a, math.sqrt(x0 @ x0 - a * a)])
    s = np.concatenate([xh0, [0.5 * x0 @ x0], xh0 - x0, [0.0]])

    def u1(xh, ep):
        x = xh - ep
        return math.sqrt(0.5 * x @ x) + math.sqrt(0.5 * xh @ xh)

    def obs(t, s):
        xh, ep, e3 = s[:2], s[3:5], s[5]
        u = u1(xh, ep)
        return np.concatenate([A @ xh + B * u - B * u * e3, [u * xh[1] - alpha * e3],
                               A @ ep - u * B * e3, [u * ep[1] - alpha * e3]])

    def stab(t, s):
        xh, ep, e3 = s[:2], s[3:5], s[5]
        ua = -(K @ xh)
        uc = u1(xh, ep) if faithful else ua
        return np.concatenate([A @ xh + B * ua - B * uc * e3, [ua * xh[1] - alpha * e3],
                               A @ ep - ua * B * e3, [ua * ep[1] - alpha * e3]])

    vmax, eps = [], []
    t0 = 0.0
    for _ in range(n_cycles):
        vm = 0.0
        for f in (obs, stab):
            sol = solve_ivp(f, (t0, t0 + T), s, method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
            S = sol.sol(np.linspace(t0, t0 + T, 17)).T
            X = S[:, :2] - S[:, 3:5]
            vm = max(vm, float(np.max(np.sum(X * X, 1) + np.sum(S[:, :2] ** 2, 1))))
            s = sol.y[:, -1].copy()
            t0 += T
        eps.append(float(np.linalg.norm(s[3:])))
        x = s[:2] - s[3:5]
        s[2], s[5] = 0.5 * x @ x, 0.0
        vmax.append(vm)
    return np.array(vmax), np.array(eps)


OTHER = [
    ("damped, d = 1/16", [[-0.0625, 1.0], [-1.0, -0.0625]], [0.0, 1.0]),
    ("fast, ω = 2", [[0.0, 2.0], [-2.0, 0.0]], [0.0, 1.0]),
    ("input along (1, 1)", [[0.0, 1.0], [-1.0, 0.0]], [1.0, 1.0]),
    ("anti-damped, d = −1/16", [[0.0625, 1.0], [-1.0, 0.0625]], [0.0, 1.0]),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=".", help="directory of the figures (default .)")
    ap.add_argument("--cycles", type=int, default=1000, help="cycles from the authors' state (default 1000)")
    ap.add_argument("--random", type=int, default=256, help="size of the random set (default 256)")
    ap.add_argument("--quick", action="store_true", help="200 cycles, 64 random states, 60 cycles elsewhere")
    args = ap.parse_args()
    n_cyc = 200 if args.quick else args.cycles
    n_rand = 64 if args.quick else args.random
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    design = SwitchingDesign.authors(oscillator())
    study = switching_study(design, n_cycles=n_cyc, n_random=n_rand, random_cycles=min(400, n_cyc))
    for name, fig in draw_switching_figures(study).items():
        fig.savefig(out / f"oscillator_{name}.png", dpi=120)
    report: dict = {"certified": design.observer.dissipativity().to_dict(), "study": study.summary}

    # 2. the published script against the plant driven by the applied input
    n_cmp = 60 if args.quick else 200
    vf, ef = authors_script(n_cmp, faithful=True)
    vc, ec = authors_script(n_cmp, faithful=False)
    ours = study.authors
    spp_c = (ours.t.size - 1) // (len(ours.phases) // 2)
    e_ours = ours.eps_norm[0, 1:].reshape(-1, spp_c)[:n_cmp, -1]  # ‖ε‖ at the cycle ends, before the reset
    tc = 2 * design.T * np.arange(1, n_cmp + 1)
    h = n_cmp // 2
    report["authors_script"] = {
        "cycles": n_cmp,
        "as_published": {"V_max_cycles_10_last": [float(vf[9]), float(vf[-1])], "eps_last": float(ef[-1]),
                         "log10_slope_second_half": float(np.polyfit(tc[h:], np.log10(vf[h:]), 1)[0])},
        "plant_driven_by_applied_input_scipy": {
            "V_max_cycles_10_last": [float(vc[9]), float(vc[-1])], "eps_last": float(ec[-1]),
            "log10_slope_second_half": float(np.polyfit(tc[h:], np.log10(vc[h:]), 1)[0])},
        "designkit_vs_scipy_applied_input_max_diff_eps_at_cycle_ends": float(np.max(np.abs(e_ours - ec))),
    }

    # 3. other problems, the same design (T = √2/‖B‖, K = 2B', α = 1), not re-tuned
    others = []
    a = math.sqrt(2.0) / 2.0
    n_o = 60 if args.quick else 200
    for name, Am, Bm in OTHER:
        p = norm_output_problem(Am, Bm, name=name)
        d = SwitchingDesign.authors(p)
        cert = d.observer.dissipativity()
        r = simulate_switching(d, [[1.0, 0.0]], [[a, a]], n_o, samples_per_phase=8, engine="numpy")
        row = {"problem": name, "A": Am, "B": Bm, "T": d.T, "K": d.K.tolist(),
               "dissipative_every_u": cert.holds, "reasons": list(cert.reasons), "status": str(r.status[0]),
               "max_abs_u": r.max_abs_u, "u_max": p.u_max, "V0": float(r.V[0, 0])}
        if r.status[0] == "horizon":
            f = envelope_decay(r, first=0.5, last=1.0)
            row |= {"V_max_last_cycle": float(f.v_max[-1]), "log10_slope_second_half": f.slope,
                    "eps_final": float(r.eps_norm[0, -1])}
        others.append(row)
    report["other_problems"] = {"cycles": n_o, "from": "x(0) = (1, 0), x̂(0) = (√2/2, √2/2)", "rows": others}
    print(json.dumps(report, indent=1, default=float))


if __name__ == "__main__":
    main()
