"""Observability along the closed loop (7): u(t) and λ_min of the sliding-window Gramian.

Simulates (7) from the paper's initial state (x₀, y₀, θ₀) = (3, 5, π/4), ẑ₀ = (−7, 5, 4) for the
chosen law and α, computes W(t₀, t₀ + T) = ∫ Φ(s, t₀)' C'C Φ(s, t₀) ds on sliding windows of the
pair (C, A + u(t)B) and prints λ_min at the windows centred on the zero crossings of u.

    .venv/bin/python examples/gramian_along_loop.py [--law smooth_step|maillot] [--a A]
        [--alpha 3] [--t-final 40] [--window 0.5] [--engine scipy|auto] [--out gramian.png]
"""

from __future__ import annotations

import argparse
import time

from designkit.feedback import maillot_law, smooth_step_law
from designkit.observability.figures import gramian_figure
from designkit.problems import drone
from designkit.report.sections.observability import gramian_along_loop


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", choices=("smooth_step", "maillot"), default="smooth_step")
    ap.add_argument("--a", type=float, default=0.1, help="maillot law: u on x̃ ≤ −ε")
    ap.add_argument("--alpha", type=float, default=3.0)
    ap.add_argument("--t-final", type=float, default=40.0)
    ap.add_argument("--window", type=float, default=0.5)
    ap.add_argument("--step", type=float, default=0.01)
    ap.add_argument("--engine", choices=("scipy", "auto", "designkit"), default="scipy")
    ap.add_argument("--out", default="gramian_along_loop.png")
    args = ap.parse_args()
    prob = drone(1.0)
    law = smooth_step_law(prob) if args.law == "smooth_step" else maillot_law(prob, a=args.a)
    t0 = time.perf_counter()
    data, loop, sg = gramian_along_loop(prob, law, args.alpha, t_final=args.t_final,
                                        window=args.window, step=args.step, engine=args.engine)
    print(f"law: {law.name}, α = {args.alpha:g}, engine {data['engine']}, "
          f"{sg.t_start.size} windows of T = {sg.window:g} in {time.perf_counter() - t0:.2f} s")
    print(f"u(t) ∈ [{data['u_range'][0]:.4g}, {data['u_range'][1]:.4g}]; "
          f"median λ_min = {data['lambda_min_median']:.3e}; "
          f"min λ_min = {data['lambda_min_min']:.3e} at t = {data['lambda_min_argmin_t_center']:.3f}")
    if not data["u_zero_crossings"]:
        print("u(t) does not cross 0 on this trajectory")
    for d in data["dips_at_zero_crossings"]:
        print(f"  u = 0 at t = {d['t_crossing']:.4f}: λ_min = {d['lambda_min']:.3e} "
              f"({d['ratio_to_median']:.3f} × median)")
    gramian_figure(loop, sg, args.alpha).savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
