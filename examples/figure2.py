"""Reproduce Figure 2 of the paper: the output-feedback loop (7) for α = 30 and α = 0.5.

Initial state (x₀, y₀, θ₀) = (3, 5, π/4), observer ẑ₀ = (−7, 5, 4); top row the drone (1) in the
(x, y)-plane, bottom row the moving frame (4) with the observer dashed; crosses mark the sign
changes of u (where the unobservable input u = 0 is crossed).

    python examples/figure2.py [OUT.png|OUT.svg] [--law maillot|smooth_step|recommended|law.json]
                               [--t-final T]

The paper's law is the C∞ law of its reference [18] (``maillot``, the default here); the paper
gives no parameters, a = 0.1, ε = 2 are designkit's.  With a > 0 that law keeps u ∈ [a, u_max], so
no crosses appear; the same family with a = −1 (``maillot_law(problem, a=-1)``) crosses u = 0 from
this initial state for α ≤ 3 (not at α = 30), ``--law recommended`` at every α tried
(:func:`designkit.simulation.crossings.figure2_crossings`).
"""

from __future__ import annotations

import argparse
import json

from designkit.problems import drone
from designkit.report.inputs import resolve_law
from designkit.report.sections.simulations import figure2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="figure2.png", help="output file (.png, .svg or .pdf)")
    ap.add_argument("--law", default="maillot", help="maillot (default), smooth_step, recommended or a .json")
    ap.add_argument("--t-final", type=float, default=60.0, help="horizon (default 60)")
    args = ap.parse_args()
    problem = drone(1.0)
    law, _ = resolve_law(args.law, problem)
    fig, trajs = figure2(problem, law, t_final=args.t_final)
    fig.savefig(args.out, dpi=130)
    summary = [tr.to_dict() | {"u_zero_times": tr.u_zero_times.tolist()} for tr in trajs]
    print(json.dumps({"figure": args.out, "law": law.name, "trajectories": summary}, indent=2))


if __name__ == "__main__":
    main()
