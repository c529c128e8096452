"""Benchmark of the observers of issue 15: constant gain against Kalman-like, and the switched design.

Two tables (``designkit.analysis.observer_comparison``), each on one set of seeded draws:

* **rotor** (Brivadis & Sacchelli's example, λ(x̂) = −x̂₁, θ = 1, S(0) = I, ΔT = 1, γ = 10,
  t_obs = 2, t_stab = 3, g_min = 5e-4, t ≤ 50): z(0) uniform in [−10, 10]², ẑ(0) − z(0) uniform in
  [−5, 5]²; rows: the switched Kalman-like design, the Kalman-like observer without switching, the
  constant gain designed by LMI (issue 13, K ≈ (0, 2)); bounded (λ saturated to [−2, 2]) and the
  authors' unbounded input (the constant-gain and unswitched rows then use ``rotor(u_max=1e6)``,
  a bound no run reaches).  Also the authors' own run from x(0) = (−10, 0), x̂(0) = (−15, 5) and
  the RK4 step's accuracy on it (h against h/2).
* **drone** (the paper's open question): the recommended law with K' = (α, 2, 0) at
  α ∈ {0.5, 3, 10, 30} against the Kalman-like observer at θ ∈ {0.5, 2}; the draws of the
  report's validation set with the disc x̄² + ȳ² ≤ 25 r² for D_k, ψ = 2.

    python benchmarks/observers.py [--rotor-n 1000] [--drone-n 200] [--seed 0] [--skip-drone]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from designkit.analysis.observer_comparison import comparison_table, drone_comparison, rotor_comparison
from designkit.feedback import recommended_law
from designkit.observers.switched import rotor_switched_design
from designkit.problems import drone, rotor
from designkit.simulation.switched import simulate_switched


def authors_run() -> None:
    """The authors' state, both variants, and the step's accuracy (h = 0.005 against h = 0.0025)."""
    for bounded in (False, True):
        d = rotor_switched_design(rotor(), bounded=bounded)
        t0 = time.perf_counter()
        r = simulate_switched(d, [-10.0, 0.0], [-15.0, 5.0], 50.0)
        wall = time.perf_counter() - t0
        r2 = simulate_switched(d, [-10.0, 0.0], [-15.0, 5.0], 50.0, steps_per_window=400)
        same = [p for p, _ in r.phases[0]] == [p for p, _ in r2.phases[0]]
        err = float(np.max(np.abs(r.final_z[0] - r2.final_z[0])))
        print(f"  authors' state, {'bounded [-2, 2]' if bounded else 'unbounded'}: {r.status[0]}, "
              f"|x(50)| = {np.linalg.norm(r.final_z[0]):.3g}, |ε(50)| = "
              f"{np.linalg.norm(r.final_zhat[0] - r.final_z[0]):.3g}, time to |x|,|ε| ≤ 0.05: "
              f"{r.time_to_target[0]:.4g}, {r.n_switches[0]} phases, min λ_min(S) = {r.min_lambda_S[0]:.4g}; "
              f"h = {r.h:g} vs h/2: same phase times {same}, |Δx(50)| = {err:.2g} ({wall * 1e3:.0f} ms)")
        print("    phases: " + ", ".join(f"{k[:3]}@{t:g}" for t, k in r.phases[0]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rotor-n", type=int, default=1000)
    ap.add_argument("--drone-n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-drone", action="store_true")
    args = ap.parse_args()
    print("== rotor, switched Kalman-like design (Brivadis & Sacchelli)")
    authors_run()
    K = None
    for bounded in (True, False):
        prob = rotor() if bounded else rotor(u_max=1e6)
        t0 = time.perf_counter()
        # unbounded: the bounded rotor's LMI gain (K ≈ (0, 2) keeps A + uB − KC's symmetric part
        # −2 e₂₂ for every u, so it is dissipative without a bound too)
        res = rotor_comparison(prob, n=args.rotor_n, seed=args.seed, bounded=bounded, K=K)
        K = res["K"]
        sw = res["switched"]
        variant = "bounded u ∈ [-2, 2]" if bounded else "unbounded (u_max = 1e6 for the FeedbackLaw rows)"
        print(f"\n-- {variant}; {res['set']}; t ≤ {res['t_final']:g}; converged = |z|, |ε| ≤ 0.05 "
              f"(switched: from time_to_target on; others: at t = 50)  [{time.perf_counter() - t0:.1f} s]")
        print(comparison_table(res))
        tt = sw.time_to_target[sw.converged]
        if tt.size:
            q = np.percentile(tt, [25, 50, 75]).round(2).tolist()
            print(f"   switched: times to target (stays) quartiles {q}, max {tt.max():.3g}; phases median "
                  f"{np.median(sw.n_switches):g}, max {sw.n_switches.max()}; "
                  f"statuses {res['rows'][0]['statuses']}")
        if res["K"] is not None:
            print(f"   constant gain K = {np.round(np.ravel(res['K']), 5).tolist()} (design_observer)")
    if args.skip_drone:
        return
    print("\n== drone, recommended law: constant gain K' = (α, 2, 0) against Kalman-like (K1)–(K2)")
    p = drone()
    t0 = time.perf_counter()
    res = drone_comparison(p, recommended_law(p), n=args.drone_n, seed=args.seed)
    print(f"{res['set']}; t ≤ {res['t_final']:g}, target ‖Π(ẑ) − (0, −r)‖ ≤ {res['target_tol']:g}, "
          f"‖ε‖ ≤ {res['eps_tol']:g}  [{time.perf_counter() - t0:.1f} s]")
    print(comparison_table(res))
    b = res["best_constant"]
    print(f"   best constant gain: {b['parameter']} ({b['converged']}/{b['n']}, "
          f"median {b['median_time']:.3g})")
    for rw in res["rows"]:
        if rw.get("kalman"):
            near = rw["min_lambda_S_near_u0"]
            nr = "—" if near is None else f"{near:.3g}"
            print(f"   Kalman-like {rw['parameter']}: min λ_min(S) {rw['min_lambda_S']:.3g} (median over "
                  f"draws {rw['median_min_lambda_S']:.3g}); where |u| ≤ 0.1: {nr} "
                  f"({100 * rw['fraction_near_u0']:.0f} % of the samples); max cond S {rw['max_cond_S']:.3g}")


if __name__ == "__main__":
    main()
