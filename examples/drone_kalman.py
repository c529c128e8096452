"""The paper's open question: the drone's law with a Kalman-like observer instead of the constant gain.

Runs :func:`designkit.analysis.observer_comparison.drone_comparison` — the recommended law with
K' = (α, 2, 0) at several α and with the Kalman-like observer (K1)–(K2) at several θ, on the same
draws of the validation set (Π(ẑ(0)) in the disc x̄² + ȳ² ≤ 25 r², ‖ε(0)‖ ≤ 2) — prints the table
and writes the report section's figure.

    python examples/drone_kalman.py [--n 200] [--t-final 200] [--out drone_kalman.png]
"""

from __future__ import annotations

import argparse

from designkit.analysis.observer_comparison import comparison_table, drone_comparison
from designkit.feedback import recommended_law
from designkit.problems import drone
from designkit.report.sections.kalman_comparison import comparison_figure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--t-final", type=float, default=200.0)
    ap.add_argument("--out", default="drone_kalman.png")
    args = ap.parse_args()
    p = drone()
    res = drone_comparison(p, recommended_law(p), n=args.n, seed=args.seed, t_final=args.t_final)
    print(res["set"])
    print(comparison_table(res))
    print(f"best constant gain: {res['best_constant']['parameter']}")
    comparison_figure(res).savefig(args.out, dpi=120)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
