"""Report section ``"embedding"``: the moving frame (3)–(4), the embedding (5), the identities.

The moving-frame form, the coordinates z(x), A, B, b, C, the relations and the paper's identities
(8), KC = A' + αe₁₁, (10), … with their status (exact sympy arithmetic in
:mod:`designkit.symbolic.identities`).  :func:`derivation_data` is also the JSON of
``designkit derive`` (keys ``moving_frame``, ``coordinates``, ``A``, ``B``, ``b``, ``C``,
``relations``).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from designkit.claims import ClaimResult
from designkit.problems import drone_identities as dids
from designkit.sections import SectionResult
from designkit.symbolic import identities as ids
from designkit.symbolic.moving_frame import rotation_matrix
from designkit.systems import Problem, SymbolicModel

if TYPE_CHECKING:  # annotations only: keeps `designkit derive` off the feedback laws (casadi)
    from designkit.report.context import ReportContext

__all__ = ["section", "derivation_data", "model_data", "identity_claim", "is_drone"]


def model_data(model: SymbolicModel | None) -> dict[str, Any] | None:
    """JSON form of ẋ = f₀(x) + u f₁(x), output h(x): states, fields, equations as strings.

    Parameters
    ----------
    model : SymbolicModel or None
        A symbolic model such as (1) or (4).

    Returns
    -------
    dict or None
        Keys ``name``, ``states``, ``input``, ``drift``, ``control_field``, ``output``,
        ``equations``; None when ``model`` is None.
    """
    if model is None:
        return None
    rhs = model.vector_field
    return {
        "name": model.name,
        "states": [str(s) for s in model.states],
        "input": str(model.input_symbol),
        "drift": [str(e) for e in model.drift],
        "control_field": [str(e) for e in model.control_field],
        "output": str(model.output),
        "equations": [f"d/dt {s} = {sp.expand(e)}" for s, e in zip(model.states, rhs, strict=True)],
    }


def is_drone(problem: Problem) -> bool:
    """Whether ``problem`` is the paper's drone (1)/(4)/(5), whose identities are the paper's claims.

    Parameters
    ----------
    problem : Problem
        The problem.

    Returns
    -------
    bool
        True for the built-in drone problem (planar model (1), moving frame (4), n = 3).
    """
    return (problem.name == "drone" and problem.original is not None and problem.reduced is not None
            and problem.system.n == 3)


def derivation_data(problem: Problem) -> dict[str, Any]:
    """The moving-frame form and the embedding of ``problem`` as JSON-ready data.

    Keys: ``moving_frame`` ({original (1), frame (3), reduced (4)} or ``None`` when the problem
    has no original planar model), ``model`` (the model that was embedded, or ``None``),
    ``coordinates`` (list of {symbol, expression} of z(x); for a problem given by matrices only
    the expression is the coordinate itself), ``A``, ``B``, ``b``, ``C`` (nested lists of
    numbers), ``relations`` (strings), ``u_min``, ``u_max``.

    Parameters
    ----------
    problem : Problem
        The problem whose derivation is shown.

    Returns
    -------
    dict
        JSON-ready data with the keys above.
    """
    sysm = problem.system
    moving_frame = None
    if problem.original is not None and problem.reduced is not None and len(problem.original.states) == 3:
        x, y, th = problem.original.states
        frame = rotation_matrix(th) * sp.Matrix([x, y])
        moving_frame = {
            "original": model_data(problem.original),
            "frame": [f"{s} = {e}" for s, e in zip(problem.reduced.states, frame, strict=True)],
            "reduced": model_data(problem.reduced),
        }
    if problem.coordinates is not None:
        exprs = [str(e) for e in problem.coordinates]
    else:
        exprs = [str(s) for s in sysm.symbols]
    return {
        "problem": problem.name,
        "moving_frame": moving_frame,
        "model": model_data(problem.reduced),
        "coordinates": [{"symbol": str(s), "expression": e}
                        for s, e in zip(sysm.symbols, exprs, strict=True)],
        "A": sysm.A.tolist(),
        "B": sysm.B.tolist(),
        "b": sysm.b.tolist(),
        "C": sysm.C.tolist(),
        "relations": [str(r) for r in sysm.relations],
        "u_min": sysm.u_min,
        "u_max": sysm.u_max,
    }


def identity_claim(identity: ids.Identity, duration_s: float = 0.0) -> ClaimResult:
    """A :class:`~designkit.claims.ClaimResult` for an exact identity (margin ∞ when it holds).

    Parameters
    ----------
    identity : Identity
        An identity of :mod:`designkit.symbolic.identities`, already decided.
    duration_s : float, optional
        The time its derivation took.

    Returns
    -------
    ClaimResult
        PASS with margin ∞ when the identity holds, FAIL otherwise.
    """
    return ClaimResult(
        id=identity.name,
        statement=identity.statement,
        method="exact sympy derivation (designkit.symbolic.identities)",
        status="PASS" if identity.holds else "FAIL",
        evidence={"residual": identity.to_dict()["residual"], "steps": identity.to_dict()["steps"]},
        margin=math.inf if identity.holds else None,
        section=identity.equation,
        duration_s=duration_s,
    )


def _identities_for(problem: Problem, quick: bool) -> list[ids.Identity]:
    if is_drone(problem):
        fns = [dids.embedding_identity, dids.manifold_invariance, dids.target_equilibrium,
               dids.reflection_symmetry, dids.error_dynamics_identity, dids.kc_identity,
               dids.lyapunov_identity, dids.observability_identity]
        if not quick:
            fns = [dids.moving_frame_identity, *fns[:1], dids.embedding_equivalence, *fns[1:3],
                   dids.rotational_symmetry, *fns[3:], dids.lemma1_bound]
        return [f() for f in fns]
    # a general problem: the identities that make sense for any state-affine system
    out = [ids.manifold_invariance(problem), ids.lyapunov_identity(problem),
           ids.observability_identity(problem, u_values=[problem.u_target])]
    return out


def section(ctx: ReportContext) -> SectionResult:
    """Section ``"embedding"``: moving frame (3)–(4), embedding (5), relations, identities.

    The embedding does not depend on the feedback law.  ``ctx.observer.at(ctx.alpha)`` gives the
    numeric gain K = (αI + A')C' shown with the symbolic one.  ``ctx.quick`` skips the slower
    derivations ((1) → (4) by two routes, the direct embedding of (1), the rotation and Lemma 1).
    For the drone the identities are claims of the paper; for another problem they are reported
    as facts about that system, without claims.

    Parameters
    ----------
    ctx : ReportContext
        The report's inputs (problem, observer, α, quick).

    Returns
    -------
    SectionResult
        Key ``"embedding"``; status ``"failed"`` with the message when a derivation raises.
    """
    problem, quick = ctx.problem, ctx.quick
    title = "State-affine embedding (5)"
    try:
        a = ctx.alpha
        data = derivation_data(problem)
        t0 = time.perf_counter()
        identities = _identities_for(problem, quick)
        elapsed = (time.perf_counter() - t0) / max(1, len(identities))
        data["identities"] = [i.to_dict() for i in identities]
        data["all_identities_hold"] = all(i.holds for i in identities)
        data["alpha"] = a
        if ctx.observer is None:
            data["gain_K"] = None
        else:  # a designed (fixed) gain does not depend on α; K(α) = K₀ then
            data["gain_K"] = np.asarray(ctx.observer.at(1.0 if a is None else a)).reshape(-1).tolist()
        if data["moving_frame"] is None:
            data["moving_frame_note"] = (
                "not applicable: the moving-frame reduction (3)→(4) needs a planar model (x, y, θ) "
                "with θ̇ = u; this problem has none")
        claims = [identity_claim(i, elapsed) for i in identities] if is_drone(problem) else []
        figures = {"manifold": _manifold_figure(problem)} if is_drone(problem) and not quick else {}
        es = ids.exact_system(problem)
        math_items: dict[str, Any] = {
            "z(x)": sp.ImmutableMatrix(problem.coordinates) if problem.coordinates is not None
            else sp.ImmutableMatrix(es.symbols),
            "A": es.A, "B": es.B, "b": es.b, "C": es.C,
        }
        if problem.reduced is not None:
            label = "(4)" if is_drone(problem) else "model"
            math_items[label] = sp.ImmutableMatrix(problem.reduced.vector_field)
        n_fail = sum(not i.holds for i in identities)
        text = (f"The observation space of the {'moving-frame model (4)' if is_drone(problem) else 'model'} "
                f"closes in dimension n = {problem.system.n}; {len(identities) - n_fail} of "
                f"{len(identities)} identities hold exactly.")
        if "moving_frame_note" in data:
            text += " The moving-frame reduction (3)→(4) is " + data["moving_frame_note"] + "."
        return SectionResult(key="embedding", title=title, data=data, claims=claims, status="ok",
                             math=math_items, text=text, figures=figures)
    except Exception as exc:  # a stage reports its failure, never raises
        return SectionResult(key="embedding", title=title, status="failed",
                             message=f"{type(exc).__name__}: {exc}")


def _manifold_figure(problem: Problem) -> Any:
    """𝒵 = {z₁ = z₂² + z₃²} with the target z* = (r², 0, −r) and the paper's printed (r², −r, 0).

    Both points lie on 𝒵; only z* is an equilibrium of (5) at u = u_max (field arrows shown).
    """
    from matplotlib.figure import Figure

    r = problem.r
    sysm = problem.system
    fig = Figure(figsize=(5.0, 4.2))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    rad = np.linspace(0.0, 1.6 * r, 12)
    ang = np.linspace(0.0, 2 * np.pi, 33)
    R, T = np.meshgrid(rad, ang)
    Z2, Z3 = R * np.cos(T), R * np.sin(T)
    ax.plot_wireframe(Z2, Z3, Z2**2 + Z3**2, color="0.7", linewidth=0.4)
    pts = {"z* = (r², 0, −r)": np.array([r * r, 0.0, -r]), "printed (r², −r, 0)": np.array([r * r, -r, 0.0])}
    for (label, z), colour in zip(pts.items(), ("C2", "C3"), strict=True):
        f = sysm.vector_field(z, problem.u_target)
        ax.scatter([z[1]], [z[2]], [z[0]], color=colour, s=30,
                   label=f"{label}: |ż| = {np.linalg.norm(f):.2g}")
        if np.linalg.norm(f) > 0:
            v = 0.4 * r * f / np.linalg.norm(f)
            ax.quiver(z[1], z[2], z[0], v[1], v[2], v[0], color=colour)
    ax.set_xlabel("z₂ = x̃")
    ax.set_ylabel("z₃ = ỹ")
    ax.set_zlabel("z₁")
    ax.set_title(r"invariant manifold $\mathcal{Z}$ and the target, u = u_max", fontsize=9)
    ax.legend(loc="upper left", fontsize=7)
    return fig
