"""Common certificate types, and the exact gain K(α) of an observer family for sympy checks."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import sympy as sp

from designkit.observers.constant_gain import ConstantGainObserver

__all__ = ["Verdict", "LyapunovCertificate", "SolveStatus", "exact_gain"]


def exact_gain(observer: ConstantGainObserver, alpha: sp.Expr) -> sp.Matrix:
    """K(α) = K₀ + αK₁ of ``observer`` as an exact sympy matrix, α a symbol or a number.

    Each float entry of K₀, K₁ is converted to the rational it represents (``nsimplify``), so for
    the paper's family (:meth:`ConstantGainObserver.paper`) of the drone this is K' = (α, 2, 0)
    and the identities (8)–(10) can be checked in exact arithmetic.

    Parameters
    ----------
    observer : ConstantGainObserver
        The gain family.
    alpha : sympy expression or float
        α (typically a positive sympy symbol).

    Returns
    -------
    sympy.Matrix
        K(α), shape (n, p).
    """
    def _q(a: np.ndarray) -> sp.Matrix:
        return sp.Matrix([[sp.nsimplify(float(v), rational=True) for v in row] for row in np.atleast_2d(a)])

    return _q(observer.K0) + alpha * _q(observer.K1)

SolveStatus = Literal["optimal", "optimal_inaccurate", "infeasible", "solver_error", "not_strict",
                      "failed", "verified_bound"]


@dataclass(frozen=True)
class Verdict:
    """Outcome of an independent re-check: ``verified``, a numeric ``margin`` and the method.

    Attributes
    ----------
    verified : bool
        Whether the re-check passed.
    margin : float or None
        By how much it holds (None when it could not run).
    method : str
        How it was re-checked.
    message : str
        Why not, when it failed.
    details : dict
        Intermediate numbers of the check.
    """

    verified: bool
    margin: float | None
    method: str
    message: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"verified": self.verified, "margin": self.margin, "method": self.method,
                "message": self.message, "details": self.details}


@dataclass(frozen=True, eq=False)
class LyapunovCertificate:
    """A Lyapunov function V(x̃, ỹ) for the feedback system (9) and what it proves.

    V decreases strictly on the annulus {c_in ≤ V ≤ c_out}: L_f V ≤ −m < 0 there, and
    G ≥ sup |∂V/∂x̃| on the annulus — the two numbers Section 3.3 needs.  ``V`` is a sympy
    expression in the symbols ``xt``, ``yt`` (x̃, ỹ).

    Subclasses (SOS certificates, cell certificates) implement :meth:`verify`.

    Attributes
    ----------
    V : sympy expression
        V in the symbols ``xt``, ``yt``.
    levels : (float, float)
        (c_in, c_out).
    m : float
        Certified inf −L_f V on the annulus.
    G : float
        Certified sup |∂V/∂x̃| on the annulus.
    status : str
        Outcome (``SolveStatus``).
    message : str
        What the certificate states, or why it failed.
    method : str
        How it was obtained.
    solve_time_s : float
        Wall time of the construction.
    law_name : str
        Name of the law.
    data : dict
        Engine-specific data (exact ingredients, solver records).
    """

    V: sp.Expr
    levels: tuple[float, float]
    m: float
    G: float
    status: str
    message: str
    method: str
    solve_time_s: float
    law_name: str
    data: dict[str, Any] = field(default_factory=dict)

    @property
    def xt(self) -> sp.Symbol:
        return sp.Symbol("xt", real=True)

    @property
    def yt(self) -> sp.Symbol:
        return sp.Symbol("yt", real=True)

    def verify(self) -> Verdict:  # pragma: no cover - overridden
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        v = self.verify()
        return {
            "V": str(self.V),
            "levels": list(self.levels),
            "m": self.m,
            "G": self.G,
            "status": self.status,
            "message": self.message,
            "method": self.method,
            "solve_time_s": self.solve_time_s,
            "law": self.law_name,
            "verified": v.verified,
            "verification": v.to_dict(),
        }
