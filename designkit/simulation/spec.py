"""The closed loop as data: which vector field the integrators integrate, and with what options.

Coupled mode — the loop (7) of the paper, for any :class:`~designkit.systems.StateAffineSystem`
with a feedback u = u(ẑ_i, ẑ_j) (``problem.feedback_indices``):

    ż = A z + u B z + b,                                               (5)
    dẑ/dt = A ẑ + u B ẑ + b − K (C ẑ − s),   s = C z + β + w(t),         (6)/(7)
    θ̇ = u,                                                             (1)

with the gain K = K₀ + α K₁ (for the paper's gain K = (αI + A')C', K₀ = A'C' and K₁ = C', so
K' = (α, 2, 0) for the drone), a constant output bias β and a zero-order-hold measurement noise
w(t) (seeded, standard deviation σ, a new sample every ``noise_dt``).  The integrated state is
Y = (z, ẑ, θ) ∈ ℝ^{2n+1}; θ is the integral of the input (the heading of the drone, used to
rebuild the original-frame trajectory by the inverse of the rotation (3)).

Feedback mode — the state-feedback loop (9) with ẑ(0) = z(0): since ε = ẑ − z obeys
ε̇ = (A + uB − KC) ε, ε ≡ 0 exactly and the loop reduces to ż = A z + u(z_i, z_j) B z + b,
θ̇ = u; the integrated state is Y = (z, θ) ∈ ℝ^{n+1} (half the work, and ε = 0 exactly, not
approximately).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.systems import Problem

__all__ = ["LoopSpec", "Options", "STATUS_NAMES", "build_spec"]

#: status codes shared by the numpy and compiled integrators.
STATUS_NAMES = (
    "running",  # 0, never returned
    "horizon",  # 1: reached t_final without entering the target neighbourhood
    "converged",  # 2: entered the target neighbourhood (stopped there, or ran on to t_final)
    "left_box",  # 3: some |z_i| or |ẑ_i| exceeded the bounding box
    "non_finite",  # 4: the vector field produced NaN or inf
    "max_steps",  # 5: step budget exhausted before t_final
    "step_too_small",  # 6: the step-size controller asked for a step below h_min
)


@dataclass(frozen=True, eq=False)
class LoopSpec:
    """The closed loop to integrate (see the module docstring for the equations)."""

    problem: Problem
    law: FeedbackLaw
    mode: str  # "coupled" | "feedback"
    A: np.ndarray
    B: np.ndarray
    b: np.ndarray
    C: np.ndarray
    K0: np.ndarray  # (n, p)
    K1: np.ndarray  # (n, p)
    fi: tuple[int, int]
    target: np.ndarray  # (2,) the feedback target (0, −r) for the drone

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def p(self) -> int:
        return self.C.shape[0]

    @property
    def ns(self) -> int:
        """Number of integrated states: 2n + 1 (coupled) or n + 1 (feedback)."""
        return (2 * self.n + 1) if self.mode == "coupled" else (self.n + 1)

    @property
    def n_controlled(self) -> int:
        """States in the error norm: z and ẑ (coupled) or z (feedback); θ is a quadrature of u."""
        return 2 * self.n if self.mode == "coupled" else self.n

    @property
    def law_indices(self) -> tuple[int, int]:
        """Indices into Y of the two coordinates the law reads."""
        off = self.n if self.mode == "coupled" else 0
        return (off + self.fi[0], off + self.fi[1])


@dataclass(frozen=True)
class Options:
    """Integration and event options (validated by the public functions)."""

    t_final: float
    rtol: float
    atol: float
    h0: float | None  # None: Hairer's starting step per trajectory
    h_min: float
    max_steps: int
    box: float
    target_tol: float
    eps_tol: float
    stop_on_target: bool
    noise_sigma: float
    bias: np.ndarray  # (p,)
    seed: int
    noise_dt: float
    t_eval: np.ndarray | None
    method: str = "dopri5"

    @property
    def noisy(self) -> bool:
        return self.noise_sigma > 0.0


def build_spec(problem: Problem, law: FeedbackLaw, mode: str, K: np.ndarray | None) -> LoopSpec:
    """Assemble the loop of ``problem`` under ``law``; ``K`` fixed (n, p) or None for the paper's gain."""
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
    if not isinstance(law, FeedbackLaw):
        raise ValueError(f"law must be a designkit FeedbackLaw; got {type(law).__name__}")
    sysm = problem.system
    if len(problem.feedback_indices) != 2:
        raise ValueError(
            "problem.feedback_indices must name the two coordinates a FeedbackLaw u(x̃, ỹ) reads; "
            f"got {problem.feedback_indices}"
        )
    if not math.isclose(law.u_max, sysm.u_max, rel_tol=1e-12):
        raise ValueError(f"law.u_max = {law.u_max:g} differs from the problem's u_max = {sysm.u_max:g}")
    n, p = sysm.n, sysm.p
    if K is None:
        # paper_gain(system, α) = (α I + A') C' = A'C' + α C'  (Section 2.2)
        K0 = sysm.A.T @ sysm.C.T
        K1 = sysm.C.T.copy()
    else:
        Km = np.array(K, dtype=float)
        if Km.ndim == 1 and p == 1:
            Km = Km.reshape(-1, 1)
        if Km.shape != (n, p):
            raise ValueError(f"K must have shape ({n}, {p}) for this system; got {Km.shape}")
        if not np.all(np.isfinite(Km)):
            raise ValueError("K has non-finite entries")
        K0, K1 = Km, np.zeros((n, p))
    return LoopSpec(
        problem=problem,
        law=law,
        mode=mode,
        A=np.array(sysm.A, float),
        B=np.array(sysm.B, float),
        b=np.array(sysm.b, float),
        C=np.array(sysm.C, float),
        K0=np.array(K0, float),
        K1=np.array(K1, float),
        fi=(int(problem.feedback_indices[0]), int(problem.feedback_indices[1])),
        target=np.array(problem.feedback_target, float),
    )
