"""Brivadis & Sacchelli's switched Kalman-like design on the rotor, reproduced and Monte-Carlo'd.

The rotor ẋ = (A + uB)x + b_u u, y = x₂ with A = B = J, b_u = (1, 0) (``designkit.problems.rotor``)
is observable at its target but not at u = −1.  The design: observation u = 0 for t_obs = 2, then
u = λ(x̂) = −x̂₁ for at least t_stab = 3 and while λ_min of the window Gramian (ΔT = 1, γ = 10)
stays ≥ g_min = 5e-4; the Kalman-like observer θ = 1, S(0) = I throughout.

Prints the authors' run (x(0) = (−10, 0), x̂(0) = (−15, 5), t ≤ 50) for the unbounded input and
within [−2, 2], writes the three figures of each (trajectory with switches, λ_min and the phases,
‖x‖² and ‖ε‖²), and runs N random initial states (z(0) ∈ [−10, 10]², ẑ(0) − z(0) ∈ [−5, 5]²)
against the Kalman-like observer without switching and the constant gain designed by LMI.

    python examples/rotor_switched_kalman.py [--n 1000] [--out-dir .]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from designkit.analysis.observer_comparison import comparison_table, rotor_comparison
from designkit.observers.switched import rotor_switched_design
from designkit.problems import rotor
from designkit.simulation.switched import simulate_switched
from designkit.simulation.switched_figures import draw_switched


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out-dir", default=".")
    args = ap.parse_args()
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    K = None
    for bounded in (False, True):
        tag = "bounded" if bounded else "unbounded"
        d = rotor_switched_design(rotor(), bounded=bounded)
        r = simulate_switched(d, [-10.0, 0.0], [-15.0, 5.0], 50.0, sample_every=10)
        print(f"{tag}: {r.status[0]}, |x(50)| = {np.linalg.norm(r.final_z[0]):.3g}, time to |x|, |ε| ≤ 0.05: "
              f"{r.time_to_target[0]:.4g}, phases: " + ", ".join(f"{k[:3]}@{t:g}" for t, k in r.phases[0]))
        fig = draw_switched(r, d.g_min, title=f"rotor, switched Kalman-like design ({tag} input)")
        path = out / f"rotor_switched_{tag}.png"
        fig.savefig(path, dpi=120)
        print(f"  figure: {path}")
        prob = rotor() if bounded else rotor(u_max=1e6)
        res = rotor_comparison(prob, n=args.n, seed=args.seed, bounded=bounded, K=K)
        K = K if K is not None else res["K"]
        print(f"  {res['set']}")
        print(comparison_table(res))


if __name__ == "__main__":
    main()
