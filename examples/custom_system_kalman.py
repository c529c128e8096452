"""A Kalman-like observer for ``examples/custom_system.toml`` (the elliptic-range vehicle).

That problem has no dissipative constant-gain observer (issue 13: ``design_observer`` finds an
unobservable Jordan block of (C, A) at u = 0), so the Kalman-like observer (K1)–(K2) is its
observer here, with the recommended law on (ẑ₂, ẑ₄) = (x̃, ỹ).  The script says what is
*certified* and what is only *observed*:

* certified (exact): the identity (K3) d/dt(ε'Sε) = −θ ε'Sε − ‖Cε‖² for this system's matrices
  and every input (sympy), and the frozen pair (C, A + u*B) observable at the target's u* = 1
  (det of the observability matrix ≠ 0, exact);
* observed (simulation): convergence from N draws (the disc of radius 5r around the target for
  (ẑ₂, ẑ₄), ‖ε(0)‖ ≤ 2), the times, and λ_min(S) along the loop — S loses rank where u ≈ 0, and
  nothing here proves it stays bounded below.

The same runs are the report's ``kalman_comparison`` section for this problem
(``designkit report --problem examples/custom_system.toml``), and one trajectory is
``designkit simulate --problem examples/custom_system.toml --observer kalman --z0 … --zhat0 …``.

    python examples/custom_system_kalman.py [--n 100] [--theta 0.5,2]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import sympy as sp

import designkit
from designkit.analysis.observer_comparison import comparison_table, drone_comparison
from designkit.observers.kalman_identity import kalman_identity
from designkit.report.inputs import resolve_law, resolve_problem
from designkit.symbolic.identities import exact_system


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--theta", default="0.5,2")
    ap.add_argument("--t-final", type=float, default=200.0)
    ap.add_argument("--problem", default=None, help="the problem file (default: examples/custom_system.toml)")
    args = ap.parse_args()
    # the repository's examples/ (found from the package, so that it works from any directory)
    repo = Path(designkit.__file__).resolve().parents[1]
    path = args.problem or str(repo / "examples" / "custom_system.toml")
    prob = resolve_problem(path)
    law, _ = resolve_law(None, prob)
    ident = kalman_identity(prob)
    es = exact_system(prob)
    u = sp.Rational(prob.u_target).limit_denominator(10**6) if prob.u_target else 0
    F = sp.Matrix(es.A) + u * sp.Matrix(es.B)
    C = sp.Matrix(es.C)
    O = sp.Matrix.vstack(*[C * F**k for k in range(F.shape[0])])
    print(f"{prob.name}: n = {prob.system.n}, law {law.name}")
    print("certified:")
    print(f"  (K3) exact for every u: {ident.holds}")
    print(f"  det of the observability matrix of (C, A + u*B) at u* = {u}: {sp.factor(O.det())}")
    thetas = tuple(float(v) for v in args.theta.split(","))
    res = drone_comparison(prob, law, n=args.n, seed=args.seed, thetas=thetas, t_final=args.t_final)
    print("observed:")
    print("  " + res["set"].replace("𝒵", "the manifold"))
    if res["constant_note"]:
        print("  " + res["constant_note"])
    print(comparison_table(res))


if __name__ == "__main__":
    main()
