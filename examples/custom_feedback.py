"""Custom feedback design for the drone: write a law, check it, certify it, compare, synthesize.

    python examples/custom_feedback.py [--u-max 1.0] [--synthesize]

1. A hand-written law of the structure-preserving kind, u = u_max(1 − 2s) with
   s = m⁴/(1 + m⁴ + Y²)·c, m = max(0, −x̄/r) — bounded by construction, u = u_max on {x̄ ≥ 0},
   C³ — given as a :class:`designkit.feedback.FeedbackLaw` with numpy, CasADi, sympy and interval
   views; ``law.check()`` tests the bound, u(target) = u_max and the declared smoothness class.
2. Its GAS certificate (V = x̄² + ȳ², V̇ = 2x̄(1 − r u), LaSalle) — sympy may leave the sign of
   u_max − u undecided for a hand-written formula, and the certificate then says so.
3. Evaluation against the baseline and the recommended (synthesized) law on 40 states.
4. Optionally a fresh IPOPT synthesis (``--synthesize``, about 20 s).
"""

from __future__ import annotations

import argparse
import math

import casadi as ca
import numpy as np
import sympy as sp

from designkit.analysis.law_evaluation import evaluate_law, evaluation_states
from designkit.feedback import (
    FeedbackLaw,
    half_plane_gas_certificate,
    recommended_law,
    smooth_step_law,
    synthesize,
)
from designkit.problems import drone


def my_law(u_max: float, c: float = 20.0) -> FeedbackLaw:
    """u = u_max(1 − 2s), s = c m⁴ / (1 + c m⁴ + Y²), m = max(0, −x̃/r), Y = (ỹ + r)/r."""
    r = 1.0 / u_max

    def numpy_fn(xt, yt):
        m = np.maximum(0.0, -np.asarray(xt, float) / r)
        Y = (np.asarray(yt, float) + r) / r
        q = c * m**4
        return u_max * (1.0 - 2.0 * (q / (1.0 + q + Y * Y)))

    def casadi_fn(xt, yt):
        m = ca.fmax(0.0, -xt / r)
        Y = (yt + r) / r
        q = c * m**4
        return u_max * (1.0 - 2.0 * q / (1.0 + q + Y * Y))

    def sympy_fn(xt, yt):
        R, C = sp.nsimplify(r), sp.nsimplify(c)
        m, Y = -xt / R, (yt + R) / R
        return sp.Piecewise((sp.nsimplify(u_max), xt >= 0),
                            (sp.nsimplify(u_max) * (1 - 2 * C * m**4 / (1 + C * m**4 + Y**2)), True))

    def interval_fn(xlo, xhi, ylo, yhi):
        # s is increasing in m and decreasing in Y²: evaluate at the box corners that extremize them
        mlo, mhi = np.maximum(0.0, -xhi / r), np.maximum(0.0, -xlo / r)
        Ylo, Yhi = (ylo + r) / r, (yhi + r) / r
        y2lo = np.where((Ylo <= 0) & (Yhi >= 0), 0.0, np.minimum(Ylo**2, Yhi**2))
        y2hi = np.maximum(Ylo**2, Yhi**2)
        slo = c * mlo**4 / (1 + c * mlo**4 + y2hi)
        shi = c * mhi**4 / (1 + c * mhi**4 + y2lo)
        pad = 1e-13 * u_max
        return (np.maximum(u_max * (1 - 2 * shi) - pad, -u_max),
                np.minimum(u_max * (1 - 2 * slo) + pad, u_max))

    return FeedbackLaw(name=f"my quartic law (c={c:g})", kind="custom", u_max=u_max, target=(0.0, -r),
                       params={"c": c}, smoothness=3, numpy_fn=numpy_fn, casadi_fn=casadi_fn,
                       sympy_fn=sympy_fn, interval_fn=interval_fn)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--u-max", type=float, default=1.0)
    ap.add_argument("--synthesize", action="store_true")
    a = ap.parse_args()
    p = drone(a.u_max)
    law = my_law(a.u_max)
    chk = law.check()
    print(f"{law.name}: bound/target/smoothness check ok = {chk.ok}; max |u| = {chk.max_abs_u:.6g}; "
          f"{'; '.join(chk.messages) or 'no messages'}")
    cert = half_plane_gas_certificate(p, law)
    print(f"structural GAS certificate: ok = {cert['ok']}")
    for name, step in cert["steps"].items():
        print(f"  {name}: {step['ok']} — {step['detail']}")
    if not cert["ok"]:
        print("  (the certificate is not claimed; a sign sympy cannot decide is reported, not assumed)")
    laws = [smooth_step_law(p), law, recommended_law(p)]
    if a.synthesize:
        res = synthesize(p, max_iter=40)
        print(f"fresh synthesis: {res.status}, J {res.cost_start:.4g} → {res.cost:.4g}")
        laws.append(res.law)
    X = evaluation_states(p, n=40)
    print(f"\n{'law':<56} {'reached':>8} {'median':>8} {'max':>8}")
    for lw in laws:
        ev = evaluate_law(p, lw, X, horizon=600.0, simulator_engine="numpy")
        med = ev.median_time if math.isfinite(ev.median_time) else math.inf
        print(f"{lw.name:<56} {ev.fraction_reached:8.3f} {med:8.2f} {ev.max_time:8.2f}")


if __name__ == "__main__":
    main()
