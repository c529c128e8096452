"""Benchmark: certified α₀ (Theorem 2) plus Monte Carlo validation with 10⁴ samples at α₀.

Target (issue 7): certificate + validation within 60 s on 2 cores for the drone with the
recommended (synthesized) law.  Prints each stage's wall time and the figures; the kernel
compilation of the simulator is timed separately (it is cached across runs).

    python benchmarks/semiglobal.py [--law recommended|paper|baseline] [--psi 1] [--level 25]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--law", default="recommended")
    ap.add_argument("--psi", type=float, default=1.0)
    ap.add_argument("--level", type=float, default=25.0)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--u-max", type=float, default=1.0)
    ap.add_argument("--full-verify", action="store_true",
                    help="also re-check every cell with mpmath.iv (slower; not in the 60 s budget)")
    args = ap.parse_args()

    from designkit.analysis.validate import sample_B, validate
    from designkit.certificates.semiglobal import semiglobal_certificate
    from designkit.problems import drone
    from designkit.report.inputs import resolve_law

    p = drone(args.u_max)
    law, src = resolve_law(None if args.law == "recommended" else args.law, p)
    print(f"law: {law.name} ({src}); B: psi = {args.psi}, disc level c = {args.level}")

    t0 = time.perf_counter()
    sg = semiglobal_certificate(p, law, psi=args.psi, level=args.level)
    t_cert = time.perf_counter() - t0
    t0 = time.perf_counter()
    v = sg.verify()
    t_ver = time.perf_counter() - t0
    print(f"certificate: status {sg.status}, alpha_0 = {sg.alpha_0:.6g}, m = {sg.m:.6g} "
          f"(sampled {sg.lyapunov.m_sampled:.6g}), G = {sg.G:.6g}, R = {sg.R:.6g}, "
          f"dist = {sg.dist:.6g}, tau = {sg.tau:.6g}, levels = {tuple(round(c, 4) for c in sg.levels)}, "
          f"cells = {len(sg.lyapunov.leaves)}")
    print(f"  time: certify {t_cert:.2f} s, verify {t_ver:.2f} s "
          f"(verified={v.verified}, margin {v.margin:.3g})")

    if args.full_verify:
        t0 = time.perf_counter()
        vf = sg.lyapunov.verify(full=True)
        print(f"  full mpmath.iv re-check of all {len(sg.lyapunov.leaves)} cells: verified={vf.verified} "
              f"({time.perf_counter() - t0:.2f} s, outside the budget)")

    # warm-up: compile the kernel for this law + monitor (cached on disk across runs)
    t0 = time.perf_counter()
    validate(p, law, alpha=sg.alpha_0, psi=sg.psi, cert=sg.lyapunov, samples=4, seed=99)
    t_compile = time.perf_counter() - t0
    print(f"kernel warm-up (compile or cache load): {t_compile:.2f} s")

    t0 = time.perf_counter()
    out = validate(p, law, alpha=sg.alpha_0, psi=sg.psi, cert=sg.lyapunov, samples=args.samples, seed=0)
    t_val = time.perf_counter() - t0
    print(f"validation at alpha_0 with {out['samples']} samples ({out['engine']}): "
          f"bounded {out['stayed_bounded']}, eps non-increasing {out['eps_nonincreasing']}, "
          f"converged {out['converged']} (‖Π(ẑ) − target‖ < {out['target_tol']:g}, ‖ε‖ < "
          f"{out['eps_tol']:g} before t = {out['t_final']:g}); max V/c_out = {out['max_V_over_c_out']:.4f}; "
          f"median time to target {out['median_time_to_target']}")
    print(f"  time: {t_val:.2f} s")
    total = t_cert + t_ver + t_val
    print(f"TOTAL certificate + verify + validation(10^4): {total:.2f} s (target ≤ 60 s) "
          f"{'OK' if total <= 60 else 'OVER'}")
    z0, zh0 = sample_B(p, sg.lyapunov, sg.psi, 3, seed=0)
    print("example initial states (z0, zhat0):", np.round(z0[0], 3), np.round(zh0[0], 3))


if __name__ == "__main__":
    main()
