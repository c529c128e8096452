"""Observability diagnostics of a problem: the summary behind ``designkit observability``.

Frozen ranks of (C, A + uB) at the input bounds, the singular input set, the nonlinear rank
condition of the reduced model and the error pair (C, A + uB − KC) at the bounds.
"""

from __future__ import annotations

from typing import Any

from designkit.observability.error_pair import error_pair_observability
from designkit.observability.frozen import frozen_observability
from designkit.observability.nonlinear import nonlinear_rank
from designkit.observability.singular import singular_inputs
from designkit.systems import Problem

__all__ = ["summary"]

def _key(u: float) -> str:
    return repr(float(u))


def summary(problem: Problem, *, alpha: float = 3.0) -> dict[str, Any]:
    """Frozen ranks at u_min, 0, u_max (and at the singular inputs in bounds), the singular input
    set, the nonlinear rank condition of the reduced model (None without a symbolic model) and
    the error pair at the input bounds.  JSON-ready; keys of ``rank_at`` are ``repr(float(u))``.

    Parameters
    ----------
    problem : Problem
        The problem (5) (with its symbolic models, if any).
    alpha : float, optional
        α of the paper's gain K' = (α, 2, 0) for the error pair.

    Returns
    -------
    dict
        Keys ``problem``, ``n``, ``rank_at``, ``sigma_min_at``, ``singular_inputs``,
        ``singular_inputs_exact``, ``singular_inputs_in_bounds``, ``never_observable``,
        ``generic_rank``, ``gcd_of_maximal_minors``, ``nonlinear``, ``nonlinear_original``,
        ``error_pair``, and ``error_pair_unstable_at`` (the inputs where that pair has Re λ > 0)
        only when there are such inputs.

    Raises
    ------
    ValueError
        If ``problem`` is not a :class:`~designkit.systems.Problem`.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a Problem; got {type(problem).__name__}")
    sysm = problem.system
    sing = singular_inputs(sysm)
    us = {sysm.u_min, sysm.u_max}
    if sysm.u_min <= 0.0 <= sysm.u_max:
        us.add(0.0)
    us.update(sing.in_bounds)
    frozen = [frozen_observability(sysm, u) for u in sorted(us)]
    # for a model embedded in (5) of dimension n_z, orders ≤ n_z − 1 span the whole
    # codistribution (d L_f^k h = C (A + uB)^k ∂z/∂x and Cayley–Hamilton), so use that order
    nl = None
    if problem.reduced is not None:
        nl = nonlinear_rank(problem.reduced,
                            max_order=max(len(problem.reduced.states), sysm.n - 1))
    nl_orig = None
    if problem.original is not None and problem.original is not problem.reduced:
        nl_orig = nonlinear_rank(problem.original)
    pairs = [e.to_dict() for e in error_pair_observability(sysm, alpha)]
    out: dict[str, Any] = {
        "problem": problem.name,
        "n": sysm.n,
        "rank_at": {_key(f.u): f.rank for f in frozen},
        "sigma_min_at": {_key(f.u): f.sigma_min for f in frozen},
        "singular_inputs": list(sing.values),
        "singular_inputs_exact": [str(e) for e in sing.exact],
        "singular_inputs_in_bounds": list(sing.in_bounds),
        "never_observable": sing.never_observable,
        "generic_rank": sing.generic_rank,
        "gcd_of_maximal_minors": str(sing.gcd),
        "nonlinear": nl.to_dict() if nl is not None else None,
        "nonlinear_original": nl_orig.to_dict() if nl_orig is not None else None,
        "error_pair": pairs,
    }
    # inputs where the error pair of the paper's gain has an eigenvalue with Re λ > 0: the observer
    # (6) with K = (αI + A')C' diverges there (the CLI warns; no silent success).  The key exists
    # only then, so the drone's data (and certificate.json) are unchanged
    unstable = [row["u"] for row in pairs if row["max_real_eigenvalue"] > 1e-12]
    if unstable:
        out["error_pair_unstable_at"] = unstable
    return out
