"""The Lyapunov identity (K3) of the Kalman-like observer, checked exactly by sympy.

Along the plant ż = A(u) z + b(u) and the observer (K1)–(K2) of :mod:`designkit.observers.kalman`,
with ε = ẑ − z,

    d/dt (ε' S ε) = −θ ε' S ε − |C ε|²                                                    (K3)

for every input value u, every θ and every symmetric invertible S.  The check derives ε̇ from the
two vector fields (so b(u) cancels by computation, not by assumption), Ṡ from (K2), and expands
ε̇'Sε + ε'Ṡε + ε'Sε̇ + θε'Sε + |Cε|² with S a symmetric matrix of free symbols and S⁻¹ its exact
inverse (adjugate over determinant); the residual must cancel to 0 as a rational function.  It is
done twice: with the system's own exact matrices (A + uB, C, b, b_u) and with a generic n × n
matrix of free symbols in place of A(u) (the identity does not use the structure of A(u)).
"""

from __future__ import annotations

import sympy as sp

from designkit.symbolic.identities import Identity, SystemSource, U, exact_system

__all__ = ["kalman_identity"]


def _residual(Au: sp.Matrix, bu: sp.Matrix, C: sp.Matrix, n: int) -> tuple[sp.Expr, sp.Matrix, sp.Expr]:
    """(residual of (K3), ε̇ − (A(u) − S⁻¹C'C)ε, the lhs d/dt(ε'Sε)) for the given A(u), b(u), C."""
    theta = sp.Symbol("theta", positive=True)
    s = {}
    for i in range(n):
        for j in range(i, n):
            s[(i, j)] = s[(j, i)] = sp.Symbol(f"S{i + 1}{j + 1}", real=True)
    S = sp.Matrix(n, n, lambda i, j: s[(i, j)])
    Sinv = S.adjugate() / S.det()
    z = sp.Matrix(sp.symbols(f"z1:{n + 1}", real=True))
    zh = sp.Matrix(sp.symbols(f"zhat1:{n + 1}", real=True))
    z_dot = Au * z + bu
    zh_dot = Au * zh + bu - Sinv * C.T * (C * zh - C * z)  # (K1) with s = C z
    S_dot = -theta * S - Au.T * S - S * Au + C.T * C  # (K2)
    eps = zh - z
    eps_dot = zh_dot - z_dot
    lhs = (eps_dot.T * S * eps + eps.T * S_dot * eps + eps.T * S * eps_dot)[0, 0]
    rhs = -theta * (eps.T * S * eps)[0, 0] - (eps.T * C.T * C * eps)[0, 0]
    residual = sp.cancel(sp.together(sp.expand(lhs - rhs)))
    err_form = (eps_dot - (Au - Sinv * C.T * C) * eps).applyfunc(lambda e: sp.cancel(sp.together(e)))
    return residual, err_form, lhs


def kalman_identity(system: SystemSource) -> Identity:
    """(K3): d/dt(ε'Sε) = −θ ε'Sε − |Cε|² along (5) and (K1)–(K2), exactly, for every u.

    Parameters
    ----------
    system : Embedding, Problem, StateAffineSystem or ExactSystem
        The system (5) (its A, B, C, b, b_u converted to exact rationals when numeric).

    Returns
    -------
    Identity
        ``holds`` when the residual cancels to 0 both with the system's A + uB and with a generic
        matrix in place of A(u), and the error dynamics is ε̇ = (A(u) − S⁻¹C'C)ε.

    Raises
    ------
    ValueError
        If ``system`` is none of the accepted types.
    """
    es = exact_system(system)
    n = es.A.shape[0]
    Au = sp.Matrix(es.A) + U * sp.Matrix(es.B)
    b_u = sp.zeros(n, 1) if es.b_u is None else sp.Matrix(es.b_u)
    bu = sp.Matrix(es.b) + U * b_u
    C = sp.Matrix(es.C)
    res_sys, err_sys, lhs = _residual(Au, bu, C, n)
    F = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"F{i + 1}{j + 1}", real=True))
    beta = sp.Matrix(sp.symbols(f"beta1:{n + 1}", real=True))
    res_gen, err_gen, _ = _residual(F, beta, C, n)
    holds = res_sys == 0 and res_gen == 0 and all(e == 0 for e in err_sys) and all(e == 0 for e in err_gen)
    return Identity(
        name="kalman_lyapunov_identity",
        equation="(K3)",
        statement="Along (5) and the Kalman-like observer (K1)–(K2): d/dt(ε'Sε) = −θ ε'Sε − |Cε|², for "
                  "every input u, every θ and every symmetric invertible S.",
        lhs=sp.simplify(lhs) if n <= 2 else lhs,
        rhs=sp.Symbol("-theta*eps'S eps - |C eps|^2"),
        residual=sp.ImmutableMatrix([[res_sys, res_gen]]),
        holds=bool(holds),
        steps=(("A(u) = A + uB", sp.ImmutableMatrix(Au)),
               ("ε̇ − (A(u) − S⁻¹C'C)ε, system's A(u)", sp.ImmutableMatrix(err_sys)),
               ("residual with a generic A(u) = F", res_gen)),
    )
