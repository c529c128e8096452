"""Figure 2's u = 0 crossings: which law crosses the unobservable input, and at which α.

The paper (Section 4) says of Figure 2 that "the strong inobservability value u = 0 is actually
crossed, at inflexion points of the trajectory", for the law of its reference [18] — whose
parameters it does not give.  designkit's ``maillot_law`` with a > 0 (its default a = 0.1, ε = 2
are designkit's choice) keeps u ∈ [a, u_max] by construction and can never cross u = 0; a law of
the same family with a < 0, or the recommended law, can.  :func:`figure2_crossings` simulates
Figure 2's initial state (x₀, y₀, θ₀) = (3, 5, π/4), ẑ₀ = (−7, 5, 4) for several laws and α and
records the sign changes of u(ẑ(t)) (located by linear interpolation on the dense output).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from designkit.feedback.law import FeedbackLaw
from designkit.simulation.engine import simulate
from designkit.systems import Problem

__all__ = ["FIGURE2_X0", "FIGURE2_ZHAT0", "figure2_crossings"]

FIGURE2_X0 = (3.0, 5.0, float(np.pi / 4))
FIGURE2_ZHAT0 = (-7.0, 5.0, 4.0)


def figure2_crossings(problem: Problem, laws: Mapping[str, FeedbackLaw],
                      alphas: Sequence[float] = (30.0, 3.0, 0.5), *, t_final: float = 60.0,
                      n_points: int = 6001, engine: str = "auto") -> list[dict[str, Any]]:
    """Sign changes of u along Figure 2's trajectory for each (law, α).

    Parameters
    ----------
    problem : Problem
        A problem with a planar original model (the drone).
    laws : mapping of str to FeedbackLaw
        Label → law (e.g. "maillot a = −1").
    alphas : sequence of float
        Values of α (the paper's Figure 2 uses 30 and 0.5).
    t_final : float
        Horizon (the figure's 60).
    n_points : int
        Dense-output samples (crossings are located between them).
    engine : str
        Simulator engine (the compiled kernel by default; "numpy" needs no compilation).

    Returns
    -------
    list of dict
        One record per (law, α): ``law``, ``kind``, ``params``, ``alpha``, ``n_sign_changes``
        (between accepted steps), ``u_zero_times`` (on the dense output), ``u_min``, ``u_max``,
        ``crosses`` (bool).

    Raises
    ------
    ValueError
        If ``laws`` is empty or an α is not positive.
    """
    if not laws:
        raise ValueError("laws must name at least one law")
    out = []
    for label, law in laws.items():
        for a in alphas:
            if not float(a) > 0:
                raise ValueError(f"alphas must be positive; got {a!r}")
            tr = simulate(problem, law, float(a), x0=FIGURE2_X0, zhat0=FIGURE2_ZHAT0,
                          t_final=float(t_final), n_points=int(n_points), engine=engine)
            zt = tr.u_zero_times
            out.append({"law": label, "kind": law.kind, "params": dict(law.params),
                        "alpha": float(a), "n_sign_changes": int(tr.n_sign_changes),
                        "u_zero_times": [float(t) for t in zt], "u_min": float(np.min(tr.u)),
                        "u_max": float(np.max(tr.u)), "crosses": bool(zt.size > 0)})
    return out
