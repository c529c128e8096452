"""α sweep: the certified α₀ of Theorem 2 against the empirical threshold, for several ψ.

For B = {z(0) ∈ 𝒵, Π(ẑ(0)) ∈ D_k ⊇ {x̄² + ȳ² ≤ c}, ‖ẑ(0) − z(0)‖ ≤ ψ} and each law, prints α₀
(interval-certified, Section 3.3), the empirical threshold (bisection on α over seeded samples of
B: the smallest α at which every sample stays in D_{k+1}, keeps ‖ε‖ non-increasing and converges
within the horizon) and their ratio, and saves a figure α₀(ψ), α_emp(ψ).

    python examples/alpha_sweep.py [--level 25] [--samples 200] [--out alpha_sweep.png]
"""

from __future__ import annotations

import argparse


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--level", type=float, default=25.0)
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--psis", type=float, nargs="+", default=[1.0, 2.0, 5.0, 10.0])
    ap.add_argument("--out", default="alpha_sweep.png")
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from designkit.analysis.validate import validate
    from designkit.certificates.semiglobal import default_law, semiglobal_certificate
    from designkit.feedback import maillot_law
    from designkit.problems import drone

    p = drone(1.0)
    laws = {"paper": maillot_law(p), "recommended": default_law(p)}
    fig, ax = plt.subplots(figsize=(5, 4))
    print(f"{'law':12s} {'psi':>6s} {'alpha_0':>10s} {'alpha_emp':>10s} {'ratio':>8s}  failures below")
    for name, law in laws.items():
        a0s, aes = [], []
        for psi in args.psis:
            sg = semiglobal_certificate(p, law, psi=psi, level=args.level)
            out = validate(p, law, alpha=sg.alpha_0, psi=psi, cert=sg.lyapunov, samples=args.samples,
                           find_threshold_flag=True)
            ae = out.get("alpha_empirical") or float("nan")
            a0s.append(sg.alpha_0)
            aes.append(ae)
            print(f"{name:12s} {psi:6.2f} {sg.alpha_0:10.4g} {ae:10.4g} {sg.alpha_0 / ae:8.3g}  "
                  f"{out.get('failure_kinds_below_threshold')}")
        (line,) = ax.loglog(args.psis, a0s, "o-", label=f"{name}: certified α₀")
        ax.loglog(args.psis, aes, "s--", color=line.get_color(), label=f"{name}: empirical")
    ax.set_xlabel("ψ (bound on ‖ε(0)‖)")
    ax.set_ylabel("α")
    ax.set_title(f"Theorem 2 for the disc c = {args.level:g}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"figure: {args.out}; samples per threshold: {args.samples}; seed 0")


if __name__ == "__main__":
    main()
