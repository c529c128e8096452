"""Feedback benchmark (issue 5): every built-in and the synthesized law on the evaluation set.

Evaluation set: 200 states (x̃, ỹ) uniform in [−10r, 10r]² (numpy default_rng(0)), horizon 3000,
neighbourhood ‖(x̃, ỹ) − (0, −r)‖ < 0.05 r.  Per law: fraction reaching it, median and max time,
and the ratio of the median to the time-optimal median (CasADi OCP on the first 50 states): "med50/opt"
compares medians on the same 50 states, "med/opt" the 200-state median with the 50-state optimum.
Targets: the synthesized law reaches from all 200 states with median ≤ 0.5× the baseline's
(smooth step k = 3, w = 0.3); its ratio to the time-optimal median is printed (aim ≤ 5).

    python benchmarks/feedback.py                 # u_max = 1 and 2, all laws
    python benchmarks/feedback.py --u-max 1 --skip-paper --engine scipy
    python benchmarks/feedback.py --resynthesize   # plus a fresh IPOPT synthesis per u_max
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from designkit.analysis.law_evaluation import evaluate_law, evaluation_states, time_optimal_times
from designkit.feedback import (
    maillot_law,
    recommended_law,
    smooth_step_law,
    synthesize,
)
from designkit.problems import drone


def fmt(v: float) -> str:
    return "   inf" if not math.isfinite(v) else f"{v:8.3f}"


def run(u_max: float, skip_paper: bool, engine: str, n_opt: int,
        resynthesize: bool = False) -> dict[str, float]:
    p = drone(u_max)
    X = evaluation_states(p, n=200, seed=0)
    print(f"\n=== u_max = {u_max:g} (r = {p.r:g}); 200 states in [−10r, 10r]², seed 0, horizon 3000, "
          f"tol 0.05 r ===")
    t0 = time.perf_counter()
    T_opt, st = time_optimal_times(p, X[:n_opt])
    ok = np.isfinite(T_opt)
    med_opt = float(np.median(T_opt[ok])) if ok.any() else math.nan
    print(f"time-optimal (CasADi OCP, first {n_opt} states): {int(ok.sum())}/{n_opt} solved, "
          f"median {med_opt:.3f}, max {np.nanmax(T_opt):.3f}  [{time.perf_counter() - t0:.1f} s]")
    laws = [("baseline", smooth_step_law(p, k=3, w=0.3)), ("synthesized", recommended_law(p))]
    if not skip_paper:
        laws.insert(0, ("paper", maillot_law(p)))
    if resynthesize:
        t1 = time.perf_counter()
        res = synthesize(p)
        print(f"fresh synthesis at u_max = {u_max:g}: {res.status}, J {res.cost_start:.5g} → {res.cost:.5g}, "
              f"{res.iterations} iterations [{time.perf_counter() - t1:.1f} s]")
        laws.append(("fresh", res.law))
    print(f"{'law':<54} {'reached':>8} {'median':>9} {'max':>9} {'med50/opt':>9} {'med/opt':>8} "
          f"{'engine':>19} {'wall':>7}")
    out: dict[str, float] = {"T_opt_median": med_opt}
    for key, law in laws:
        ev = evaluate_law(p, law, X, horizon=3000.0, tol=0.05, engine=engine)
        # ratio to the time-optimal median on the same first n_opt states
        t_first = ev.times[:n_opt]
        med_first = float(np.median(t_first)) if np.all(np.isfinite(t_first)) else math.inf
        ratio = med_first / med_opt if math.isfinite(med_opt) else math.nan
        ratio_all = ev.median_time / med_opt if math.isfinite(med_opt) else math.nan
        print(f"{law.name:<54} {ev.fraction_reached:8.3f} {fmt(ev.median_time):>9} {fmt(ev.max_time):>9} "
              f"{ratio:9.3f} {ratio_all:8.3f} {ev.engine:>19} {ev.wall_time_s:6.1f}s")
        if ev.fraction_reached < 1:
            print(f"{'':<4}not all reached: median distance to the target at the end "
                  f"{ev.median_final_distance_r:.4f} r (neighbourhood 0.05 r)")
        out[f"{key}_fraction"] = ev.fraction_reached
        out[f"{key}_median"] = ev.median_time
        out[f"{key}_ratio_opt"] = ratio
    frac_ok = out["synthesized_fraction"] == 1.0
    speed = out["synthesized_median"] / out["baseline_median"]
    print(f"target 1 — synthesized reaches from all 200 states: "
          f"{'MET' if frac_ok else 'NOT MET'} (fraction {out['synthesized_fraction']:.3f})")
    print(f"target 2 — synthesized median ≤ 0.5 × baseline median: {'MET' if speed <= 0.5 else 'NOT MET'} "
          f"({out['synthesized_median']:.3f} / {out['baseline_median']:.3f} = {speed:.3f})")
    rat = out["synthesized_ratio_opt"]
    rat_all = out["synthesized_median"] / med_opt
    met = "MET" if max(rat, rat_all) <= 5 else "NOT MET"
    print(f"aim — synthesized median / time-optimal median ≤ 5: {met} "
          f"({rat:.3f} on the same {n_opt} states; {rat_all:.3f} with the 200-state median)")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--u-max", type=float, nargs="*", default=[1.0, 2.0])
    ap.add_argument("--skip-paper", action="store_true", help="skip the (very slow to converge) paper's law")
    ap.add_argument("--engine", default="auto", choices=["auto", "simulator", "scipy"])
    ap.add_argument("--n-opt", type=int, default=50, help="states solved time-optimally")
    ap.add_argument("--resynthesize", action="store_true",
                    help="also run designkit.feedback.synthesize afresh and evaluate that law")
    a = ap.parse_args()
    for um in a.u_max:
        run(um, a.skip_paper, a.engine, a.n_opt, a.resynthesize)


if __name__ == "__main__":
    main()
