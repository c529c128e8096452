"""Benchmark: both certified α₀ of Theorem 2, validation at α₀, and the empirical thresholds.

For the drone with the recommended law and B = {Π(ẑ(0)) ∈ D_k ⊇ disc x̄² + ȳ² ≤ level,
‖ε(0)‖ ≤ ψ}, prints

* the paper's proof (Lemma 1 chain: m, G, R, τ → α₀_paper) and the dissipation bound (identity
  (10) + band crossing → α₀), each with its W, levels, time and verification;
* Monte Carlo validation at α₀ with ``--samples`` states (bounded decided by the dissipation
  tail, converged within T_c(α₀));
* the empirical boundedness and convergence thresholds by adversarial search (samples, horizon
  and method printed), and the ratios α₀/α_bounded, α₀_paper/α_bounded for each ``--psis``.

    python benchmarks/semiglobal.py [--law recommended|paper|baseline] [--psi 1] [--level 25]
                                    [--psis 1 2 5] [--samples 10000] [--full-verify]
"""

from __future__ import annotations

import argparse
import time


def _fmt(v: float | None) -> str:
    return "—" if v is None else f"{v:.4g}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--law", default="recommended")
    ap.add_argument("--psi", type=float, default=1.0)
    ap.add_argument("--level", type=float, default=25.0)
    ap.add_argument("--outer-ratio", type=float, default=2.0)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--psis", type=float, nargs="*", default=[1.0, 2.0, 5.0],
                    help="ψ values of the empirical threshold search (adversarial)")
    ap.add_argument("--u-max", type=float, default=1.0)
    ap.add_argument("--full-verify", action="store_true",
                    help="also re-check every cell with mpmath.iv (≈ 6 min)")
    args = ap.parse_args()

    from designkit.analysis.adversarial import (
        bounded_check,
        random_params,
        states_from_params,
        thresholds,
    )
    from designkit.analysis.validate import default_horizon, run_checks
    from designkit.certificates.dissipation import dissipation_certificate
    from designkit.certificates.semiglobal import semiglobal_certificate
    from designkit.problems import drone
    from designkit.report.inputs import resolve_law

    p = drone(args.u_max)
    law, src = resolve_law(None if args.law == "recommended" else args.law, p)
    print(f"law: {law.name} ({src}); B: ψ = {args.psi}, disc level c = {args.level}")

    t0 = time.perf_counter()
    sg = semiglobal_certificate(p, law, psi=args.psi, level=args.level)  # today's bound, its own W
    t_sg = time.perf_counter() - t0
    t0 = time.perf_counter()
    vsg = sg.verify()
    t_vsg = time.perf_counter() - t0
    print(f"paper's proof (Lemma 1 chain): alpha_0_paper = {sg.alpha_0:.6g}  [m = {sg.m:.4g}, "
          f"G = {sg.G:.4g}, R = {sg.R:.4g}, tau = {sg.tau:.4g}, levels = "
          f"{tuple(round(c, 3) for c in sg.levels)}]  certify {t_sg:.1f} s, verify {t_vsg:.1f} s "
          f"(verified={vsg.verified})")
    t0 = time.perf_counter()
    dc = dissipation_certificate(p, law, psi=args.psi, level=args.level, outer_ratio=args.outer_ratio)
    t_dc = time.perf_counter() - t0
    t0 = time.perf_counter()
    vdc = dc.verify()
    t_vdc = time.perf_counter() - t0
    print(f"dissipation bound: alpha_0 = {dc.alpha_0:.6g}  [Φ = {dc.phi:.4g}, max κ_j = "
          f"{max(dc.kappas):.4g} (sampled {max(dc.kappas_sampled):.4g}), {len(dc.kappas)} bands, "
          f"{int((dc.classes == 2).sum())} cells, levels = {tuple(round(c, 3) for c in dc.levels)}, "
          f"W: {dc.lyapunov.data.get('family')}]  certify {t_dc:.1f} s, verify {t_vdc:.1f} s "
          f"(verified={vdc.verified})")
    print(f"improvement alpha_0_paper / alpha_0 = {sg.alpha_0 / dc.alpha_0:.4g}")
    if args.full_verify:
        t0 = time.perf_counter()
        vf = dc.verify(full=True)
        print(f"  full mpmath.iv re-check of every cell: verified={vf.verified} "
              f"({time.perf_counter() - t0:.1f} s)")

    # validation at α₀ (bounded: simulated peak + dissipation tail; converged: T_c(α₀))
    x = random_params(args.samples, seed=0, boundary_fraction=0.5)
    z0, zh0 = states_from_params(p, dc.lyapunov, dc.psi, x)
    t0 = time.perf_counter()
    bc = bounded_check(p, law, dc, dc.alpha_0, z0, zh0)
    T = default_horizon(p, dc.alpha_0, dc.psi, 0.1)
    ch = run_checks(p, law, dc.lyapunov, dc.alpha_0, z0, zh0, t_final=T, target_tol=0.25 * p.r,
                    eps_tol=0.1)
    t_val = time.perf_counter() - t0
    print(f"validation at alpha_0 = {dc.alpha_0:.4g} on {args.samples} states of B (half on ∂B): "
          f"left D_k+1 {int((bc['code'] == 0).sum())}, bounded (tail decided) "
          f"{int((bc['code'] == 1).sum())}, undecided {int((bc['code'] == -1).sum())}, max W/c_out "
          f"{bc['peak'].max():.4f}; converged within T_c = {T:.4g}: {int(ch['converged'].sum())}; "
          f"{t_val:.1f} s")

    total = t_dc + t_vdc + t_val
    print(f"TOTAL dissipation certificate + verify + validation ({args.samples}): {total:.1f} s "
          f"(issue 7's budget for 10⁴: ≤ 60 s) {'OK' if total <= 60 else 'OVER'}")

    print("\nempirical thresholds (adversarial search; monotonicity in α assumed):")
    print(f"{'psi':>5} {'alpha_0':>9} {'alpha_0_paper':>13} {'alpha_bounded':>13} "
          f"{'alpha_converged':>15} {'a0/a_b':>7} {'a0p/a_b':>8}  time")
    for psi in args.psis:
        t0 = time.perf_counter()
        d = dissipation_certificate(p, law, psi=psi, lyapunov=dc.lyapunov, level=args.level)
        s = sg if psi == args.psi else semiglobal_certificate(p, law, psi=psi, level=args.level)
        th = thresholds(p, law, d, alpha_hi=max(d.alpha_0, 1.0))
        ab, ac = th["alpha_bounded"], th["alpha_converged"]
        r1 = d.alpha_0 / ab if ab else None
        r2 = s.alpha_0 / ab if ab else None
        print(f"{psi:5g} {d.alpha_0:9.4g} {s.alpha_0:13.4g} {_fmt(ab):>13} {_fmt(ac):>15} "
              f"{_fmt(r1):>7} {_fmt(r2):>8}  {time.perf_counter() - t0:.0f} s")
        for prop in ("bounded", "converged"):
            rec = th[prop]
            print(f"      {prop}: {rec['message']}; search per α: {rec['search']}; horizon: "
                  f"{rec['horizon_rule']} (longest used "
                  f"{max(h.get('longest_tail_horizon', h['t_final']) for h in rec['horizons']):.4g}); "
                  f"α tried: {[round(a, 4) for a, _, _ in rec['tried']]}")
        if ab == 0:
            print(f"      α_bounded = 0: certified α₀ = {d.alpha_0:.4g} "
                  f"{'≤ 1 (OK)' if d.alpha_0 <= 1 else '> 1'}")
        elif r1 is not None:
            print(f"      α₀/α_bounded = {r1:.3g} {'≤ 10 (OK)' if r1 <= 10 else '> 10'}")


if __name__ == "__main__":
    main()
