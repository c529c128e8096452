"""Claim: the bound of Section 3.3 and Lemma 1, proven symbolically and spot-checked by simulation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from designkit.claims import ClaimResult, timed_check
from designkit.feedback import maillot_law, smooth_step_law
from designkit.observers.constant_gain import ConstantGainObserver
from designkit.problems import drone
from designkit.problems import drone_identities as identities

CLAIM_ID = "lemma1_bound"
STATEMENT = (
    "Along (8), |ε₁(t)| ≤ e^{−αt}|ε₁(0)| + 2‖ε(0)‖(1 − e^{−αt})/α; hence (Lemma 1) for ψ, τ, η > 0 and "
    "α > α_τ = max(4ψ/η, ln(2ψ/η)/τ), ‖ε(0)‖ < ψ implies |ε₁(t)| < η for all t > τ."
)
METHOD = (
    "sympy: ε̇₁ = −αε₁ + 2ε₂ from the first row of A + uB − KC, variation of constants solves it for an "
    "arbitrary ε₂ (residual 0), ∫₀ᵗ e^{−α(t−s)}ds = (1 − e^{−αt})/α, α_τ terms; then scipy DOP853 "
    "(rtol 1e-11, atol 1e-12) on (8) with the paper's law and the smooth-step law, α ∈ {0.5, 5, 30}: "
    "the bound and ‖ε(t)‖ ≤ ‖ε(0)‖ hold at 2001 samples each, with tolerance 1e-8"
)
SECTION = "Section 3.3, Lemma 1"

TOLERANCE = 1e-8


def _closed_loop_8(law: Any, alpha: float, u_max: float) -> Any:
    """Right-hand side of (8) in w = (ε₁, ε₂, ε₃, ẑ₂, ẑ₃), with A, B, b, C of the drone and
    K' = (α, 2, 0): ε̇ = (A + uB − KC)ε, d/dt ẑ₂ = ẑ₃u + 1 − 2ε₁, d/dt ẑ₃ = −ẑ₂u, u = u(ẑ₂, ẑ₃)."""
    system = drone(u_max).system
    M0 = ConstantGainObserver.paper(system).error_matrix(0.0, alpha)
    Bm = system.B

    def rhs(_t: float, w: np.ndarray) -> np.ndarray:
        eps, zh2, zh3 = w[:3], w[3], w[4]
        u = float(law(zh2, zh3))
        de = M0 @ eps + u * (Bm @ eps)
        return np.array([*de, zh3 * u + 1.0 - 2.0 * eps[0], -zh2 * u])

    return rhs


def spot_check(alpha: float, law: Any, eps0: np.ndarray, zh0: np.ndarray, t_final: float = 12.0,
               u_max: float = 1.0) -> dict[str, float]:
    """Integrate (8) and return the worst violations of the Lemma-1 bound and of ‖ε‖ ≤ ‖ε(0)‖.

    The bound of Section 3.3 is |ε₁(t)| ≤ e^{−αt}|ε₁(0)| + 2‖ε(0)‖(1 − e^{−αt})/α and (10) gives
    ‖ε(t)‖ ≤ ‖ε(0)‖; both slacks are measured at 2001 samples of t ∈ (0, t_final].

    Parameters
    ----------
    alpha : float
        The observer's α > 0 (gain K' = (α, 2, 0)).
    law : callable
        The feedback u(ẑ₂, ẑ₃).
    eps0 : (3,) ndarray
        The initial error ε(0).
    zh0 : (2,) ndarray
        The initial (ẑ₂, ẑ₃).
    t_final : float, optional
        The horizon.
    u_max : float, optional
        The drone's turning-rate bound.

    Returns
    -------
    dict
        ``min_bound_slack``, ``min_norm_slack`` (negative means a violation), ``max_abs_eps1``,
        the sample and right-hand-side counts.

    Raises
    ------
    RuntimeError
        If the integration fails.
    """
    w0 = np.concatenate([eps0, zh0])
    t = np.linspace(0.0, t_final, 2001)
    sol = solve_ivp(_closed_loop_8(law, alpha, u_max), (0.0, t_final), w0, method="DOP853",
                    t_eval=t, rtol=1e-11, atol=1e-12)
    if not sol.success:
        raise RuntimeError(f"integration failed: {sol.message}")
    e = sol.y[:3]
    n0 = float(np.linalg.norm(eps0))
    bound = np.exp(-alpha * t) * abs(eps0[0]) + 2.0 * n0 * (1.0 - np.exp(-alpha * t)) / alpha
    # at t = 0 both sides are equal by construction; the slack is measured on the samples t > 0
    slack = (bound - np.abs(e[0]))[1:]
    norm_slack = (n0 - np.linalg.norm(e, axis=0))[1:]
    return {"alpha": alpha, "min_bound_slack": float(slack.min()),
            "min_norm_slack": float(norm_slack.min()), "max_abs_eps1": float(np.abs(e[0]).max()),
            "n_samples": int(t.size), "n_rhs_evaluations": int(sol.nfev)}


def check() -> ClaimResult:
    """Symbolic proof, then the bound on simulated trajectories of (8)."""

    def body() -> tuple[bool, dict, float | None]:
        sym = identities.lemma1_bound()
        # Figure 2's initial condition: (x, y, θ) = (3, 5, π/4), ẑ(0) = (−7, 5, 4)
        x, y, th = 3.0, 5.0, math.pi / 4
        xt, yt = math.cos(th) * x + math.sin(th) * y, -math.sin(th) * x + math.cos(th) * y
        z0 = np.array([xt**2 + yt**2, xt, yt])
        zh0 = np.array([-7.0, 5.0, 4.0])
        rng = np.random.default_rng(20200624)
        cases = [(0.5, maillot_law(1.0), zh0 - z0, zh0[1:]),
                 (30.0, maillot_law(1.0), zh0 - z0, zh0[1:]),
                 (5.0, smooth_step_law(1.0), rng.normal(0, 3, 3), rng.normal(0, 2, 2))]
        runs = [spot_check(a, law, e0, w0) for a, law, e0, w0 in cases]
        worst = min(min(r["min_bound_slack"], r["min_norm_slack"]) for r in runs)
        ok = sym.holds and worst >= -TOLERANCE
        evidence = {"symbolic": sym.to_dict(), "simulations": runs, "tolerance": TOLERANCE,
                    "alpha_tau_example(psi=10, tau=1, eta=0.1)": identities.lemma1_alpha_tau(10.0, 1.0, 0.1)}
        return ok, evidence, worst if sym.holds else None

    return timed_check(CLAIM_ID, STATEMENT, METHOD, SECTION, body)
