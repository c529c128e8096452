"""The feedback subsystem (9): the coordinates a law reads, when they form a closed system.

For a :class:`~designkit.systems.Problem` whose feedback coordinates z_F = z[feedback_indices]
evolve on their own under (5), i.e. the rows F of A, B only involve the columns F, the state
feedback loop (9) is

    ż_F = A_FF z_F + u(z_F) (B_FF z_F + b_u,F) + b_F,

and for the drone (z_F = (z₂, z₃) = (x̃, ỹ)) this is exactly (9): ẋ̃ = u ỹ + 1, ẏ̃ = −u x̃.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy as sp

from designkit.systems import Problem

__all__ = ["FeedbackSubsystem", "feedback_subsystem"]


@dataclass(frozen=True, eq=False)
class FeedbackSubsystem:
    """ż_F = A z_F + u (B z_F + b_u) + b (the closed loop (9) once u = u(z_F)), with target z_F*."""

    A: np.ndarray
    B: np.ndarray
    b: np.ndarray
    target: np.ndarray
    u_max: float
    u_min: float
    r: float
    b_u: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.b_u is None:
            object.__setattr__(self, "b_u", np.zeros(2))

    def field(self, xt: np.ndarray, yt: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The planar vector field (9) at (x̃, ỹ) for input u (vectorized).

        Parameters
        ----------
        xt, yt : ndarray
            x̃, ỹ.
        u : ndarray
            The input.

        Returns
        -------
        (ndarray, ndarray)
            (dx̃/dt, dỹ/dt).
        """
        A, B, b, bu = self.A, self.B, self.b, self.b_u
        fx = A[0, 0] * xt + A[0, 1] * yt + u * (B[0, 0] * xt + B[0, 1] * yt + bu[0]) + b[0]
        fy = A[1, 0] * xt + A[1, 1] * yt + u * (B[1, 0] * xt + B[1, 1] * yt + bu[1]) + b[1]
        return fx, fy

    def sympy_field(self, xt: sp.Expr, yt: sp.Expr, u: sp.Expr) -> sp.Matrix:
        """The same field with exact (rational) coefficients, for symbolic checks.

        Parameters
        ----------
        xt, yt : sympy.Expr
            x̃, ỹ.
        u : sympy.Expr
            The input.

        Returns
        -------
        sympy.Matrix
        """
        A = sp.Matrix(self.A.tolist()).applyfunc(sp.nsimplify)
        B = sp.Matrix(self.B.tolist()).applyfunc(sp.nsimplify)
        b = sp.Matrix(self.b.tolist()).applyfunc(sp.nsimplify)
        bu = sp.Matrix(self.b_u.tolist()).applyfunc(sp.nsimplify)
        z = sp.Matrix([xt, yt])
        return A * z + u * (B * z + bu) + b


def feedback_subsystem(problem: Problem) -> FeedbackSubsystem:
    """Extract (9) from ``problem``; ValueError if the feedback coordinates are not closed.

    Requires two feedback coordinates (a planar law u(x̃, ỹ)) whose rows of A and B vanish
    outside the feedback columns.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    FeedbackSubsystem

    Raises
    ------
    ValueError
        If the feedback coordinates are not two, or not closed under A and B.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
    idx = list(problem.feedback_indices)
    if len(idx) != 2:
        raise ValueError(f"feedback design needs a planar law: problem.feedback_indices must have 2 "
                         f"entries; got {tuple(idx)}")
    sysm = problem.system
    others = [j for j in range(sysm.n) if j not in idx]
    for nm, M in (("A", sysm.A), ("B", sysm.B)):
        leak = M[np.ix_(idx, others)] if others else np.zeros((2, 0))
        if np.any(leak != 0):
            raise ValueError(f"the feedback coordinates {tuple(idx)} are not a closed subsystem: rows "
                             f"{tuple(idx)} of {nm} involve coordinates {tuple(others)}")
    return FeedbackSubsystem(
        A=sysm.A[np.ix_(idx, idx)].copy(), B=sysm.B[np.ix_(idx, idx)].copy(),
        b=sysm.b[idx].copy(), target=problem.feedback_target.copy(), u_max=problem.u_max,
        u_min=sysm.u_min, r=problem.r if (sysm.u_max > 0 or "r" in problem.parameters) else math.inf,
        b_u=sysm.b_u[idx].copy(),
    )
