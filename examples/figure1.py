"""Figure 1 of the paper: straight trajectories that the distance output cannot tell apart.

Builds the indistinguishable pairs of Section 2.1 for the drone (1)/(4) from x₀ = (3, 5, π/4):
the rotation by 2π/3 (any input), the mirror image across the heading line under u ≡ 0 (the two
straight trajectories of Figure 1), and ỹ → −ỹ in the moving frame (4); checks each symmetry
exactly (sympy) and by DOP853 at rtol = atol = 1e-12, prints the output differences and state
distances, and writes the figure.

    .venv/bin/python examples/figure1.py [--out figure1.png] [--x0 3 5 0.785] [--t-final 10]
"""

from __future__ import annotations

import argparse

import numpy as np

from designkit.observability import figure1_pairs
from designkit.observability.figures import figure1
from designkit.problems import drone


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="figure1.png")
    ap.add_argument("--x0", nargs=3, type=float, default=(3.0, 5.0, np.pi / 4))
    ap.add_argument("--t-final", type=float, default=10.0)
    args = ap.parse_args()
    prob = drone(1.0)
    pairs = figure1_pairs(prob.original, prob.reduced, x0=args.x0, t_final=args.t_final)
    print(f"{'pair':26s} {'input':28s} {'symmetry for u':16s} {'max|Δρ²|':>10s} {'rel':>9s} "
          f"{'min dist':>9s}")
    for p in pairs:
        sym = "all u" if p.symmetry.all_inputs else "{" + ", ".join(map(str, p.symmetry.inputs)) + "}"
        s = p.simulation
        print(f"{p.name:26s} {p.input_description:28s} {sym:16s} {s.max_output_difference:10.2e} "
              f"{s.relative_output_difference:9.1e} {s.min_state_distance:9.4f}")
    fig = figure1(pairs)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
