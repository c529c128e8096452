"""Hand-off of the symbolic stage to the report: the problem and its embedding (5).

Two sections (see :mod:`designkit.sections`):

* ``problem_report_data(problem)`` → key ``"problem"``: the models (1)/(4), the system (5), the
  target (z*, u*) and the checks that z* is an equilibrium on the invariant manifold;
* ``report_data(problem, law, alpha=…)`` → key ``"embedding"``: the moving-frame form, the
  coordinates z(x), A, B, b, C, the relations and the paper's identities with their status.

``derivation_data(problem)`` is the JSON of ``designkit derive`` (keys ``moving_frame``,
``coordinates``, ``A``, ``B``, ``b``, ``C``, ``relations``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import sympy as sp

from designkit.claims import ClaimResult
from designkit.sections import SectionResult
from designkit.symbolic import identities as ids
from designkit.symbolic.moving_frame import rotation_matrix
from designkit.systems import Problem, SymbolicModel

__all__ = ["derivation_data", "report_data", "problem_report_data", "model_data", "identity_claim"]


def model_data(model: SymbolicModel | None) -> dict[str, Any] | None:
    """JSON form of ẋ = f₀(x) + u f₁(x), output h(x): states, fields, equations as strings."""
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


def _is_drone(problem: Problem) -> bool:
    return (problem.name == "drone" and problem.original is not None and problem.reduced is not None
            and problem.system.n == 3)


def derivation_data(problem: Problem) -> dict[str, Any]:
    """The moving-frame form and the embedding of ``problem`` as JSON-ready data.

    Keys: ``moving_frame`` ({original (1), frame (3), reduced (4)} or ``None`` when the problem
    has no original planar model), ``model`` (the model that was embedded, or ``None``),
    ``coordinates`` (list of {symbol, expression} of z(x); for a problem given by matrices only
    the expression is the coordinate itself), ``A``, ``B``, ``b``, ``C`` (nested lists of
    numbers), ``relations`` (strings), ``u_min``, ``u_max``.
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
    """A :class:`~designkit.claims.ClaimResult` for an exact identity (margin ∞ when it holds)."""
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
    if _is_drone(problem):
        fns = [ids.embedding_identity, ids.manifold_invariance, ids.target_equilibrium,
               ids.reflection_symmetry, ids.error_dynamics_identity, ids.kc_identity,
               ids.lyapunov_identity, ids.observability_identity]
        if not quick:
            fns = [ids.moving_frame_identity, *fns[:1], ids.embedding_equivalence, *fns[1:3],
                   ids.rotational_symmetry, *fns[3:], ids.lemma1_bound]
        return [f() for f in fns]
    # a general problem: the identities that make sense for any state-affine system
    out = [ids.manifold_invariance(problem), ids.lyapunov_identity(problem),
           ids.observability_identity(problem, u_values=[problem.u_target])]
    return out


def report_data(problem: Problem, law: Any = None, *, alpha: float, quick: bool = False) -> SectionResult:
    """Section ``"embedding"``: moving frame (3)–(4), embedding (5), relations, identities.

    ``law`` is not used (the embedding does not depend on the feedback); it is accepted for the
    uniform report contract.  ``alpha`` gives the numeric gain K = (αI + A')C' shown with the
    symbolic one.  ``quick`` skips the slower derivations ((1) → (4) by two routes, the direct
    embedding of (1), the rotation and Lemma 1).  For the drone the identities are claims of the
    paper; for another problem they are reported as facts about that system, without claims.
    """
    title = "State-affine embedding (5)"
    try:
        a = float(alpha)
        if not math.isfinite(a) or a <= 0:
            raise ValueError(f"alpha must be a positive finite number; got alpha={alpha!r}")
        import time

        data = derivation_data(problem)
        t0 = time.perf_counter()
        identities = _identities_for(problem, quick)
        elapsed = (time.perf_counter() - t0) / max(1, len(identities))
        data["identities"] = [i.to_dict() for i in identities]
        data["all_identities_hold"] = all(i.holds for i in identities)
        from designkit.observers.gains import paper_gain

        data["alpha"] = a
        data["gain_K"] = paper_gain(problem.system, a).reshape(-1).tolist()
        claims = [identity_claim(i, elapsed) for i in identities] if _is_drone(problem) else []
        figures = {"manifold": _manifold_figure(problem)} if _is_drone(problem) and not quick else {}
        es = ids.exact_system(problem)
        math_items: dict[str, Any] = {
            "z(x)": sp.ImmutableMatrix(problem.coordinates) if problem.coordinates is not None
            else sp.ImmutableMatrix(es.symbols),
            "A": es.A, "B": es.B, "b": es.b, "C": es.C,
        }
        if problem.reduced is not None:
            label = "(4)" if _is_drone(problem) else "model"
            math_items[label] = sp.ImmutableMatrix(problem.reduced.vector_field)
        n_fail = sum(not i.holds for i in identities)
        text = (f"The observation space of the {'moving-frame model (4)' if _is_drone(problem) else 'model'} "
                f"closes in dimension n = {problem.system.n}; {len(identities) - n_fail} of "
                f"{len(identities)} identities hold exactly.")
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


def _target_figure(problem: Problem) -> Any:
    from matplotlib.figure import Figure

    r = problem.r
    fig = Figure(figsize=(4.0, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    th = np.linspace(0.0, 2.0 * np.pi, 361)
    ax.plot(r * np.sin(th), -r * np.cos(th), lw=2, label=r"target set $\mathcal{T}$ (2)")
    ax.plot([0.0], [0.0], "k+", ms=10, label="origin (measured distance)")
    for t0 in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        ax.annotate("", xy=(r * np.sin(t0 + 0.25), -r * np.cos(t0 + 0.25)),
                    xytext=(r * np.sin(t0), -r * np.cos(t0)),
                    arrowprops={"arrowstyle": "->", "color": "C0"})
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"counter-clockwise circle, r = 1/u_max = {r:g}")
    ax.legend(loc="upper right", fontsize=7)
    return fig


def problem_report_data(problem: Problem) -> SectionResult:
    """Section ``"problem"``: models, system (5), target (z*, u*) and its checks.

    Checks, numerically with their residuals: A z* + u* B z* + b = 0 (max-norm) and the relations
    at z* (z* on the invariant manifold, e.g. 𝒵).  For the drone it records r = 1/u_max, the
    target set 𝒯 of (2) as a figure, and that the paper's printed z* = (r², −r, 0) is replaced by
    the true equilibrium (r², 0, −r).
    """
    title = "Problem"
    try:
        sysm = problem.system
        zt = problem.z_target
        eq_res = float(np.max(np.abs(sysm.vector_field(zt, problem.u_target))))
        rel_res = sysm.relation_residuals(zt)
        rel_max = float(np.max(np.abs(rel_res))) if rel_res.size else 0.0
        tol = 1e-9 * max(1.0, float(np.max(np.abs(zt))))
        data: dict[str, Any] = {
            "name": problem.name,
            "parameters": dict(problem.parameters),
            "system": sysm.to_dict(),
            "z_target": zt.tolist(),
            "u_target": problem.u_target,
            "feedback_indices": list(problem.feedback_indices),
            "feedback_target": problem.feedback_target.tolist(),
            "equilibrium_residual": eq_res,
            "relation_residual_at_target": rel_max,
            "tolerance": tol,
            "target_is_equilibrium": eq_res <= tol,
            "target_on_manifold": rel_max <= tol,
            "original_model": model_data(problem.original),
            "embedded_model": model_data(problem.reduced),
        }
        figures: dict[str, Any] = {}
        text = (f"State-affine system of dimension n = {sysm.n} with p = {sysm.p} output(s), "
                f"u ∈ [{sysm.u_min:g}, {sysm.u_max:g}]; target z* = {np.round(zt, 12).tolist()} at "
                f"u* = {problem.u_target:g}.")
        if _is_drone(problem):
            r = problem.r
            data["r"] = r
            data["paper_printed_target"] = [r * r, -r, 0.0]
            data["paper_printed_target_residual"] = float(np.max(np.abs(
                sysm.vector_field(np.array([r * r, -r, 0.0]), problem.u_target))))
            data["note"] = ("The paper prints z* = (r², −r, 0); the equilibrium of (5) at u = u_max on 𝒵 "
                            "is (r², 0, −r), i.e. (x̃, ỹ) = (0, −r).")
            figures["target_set"] = _target_figure(problem)
            text += " " + data["note"]
        ok = data["target_is_equilibrium"] and data["target_on_manifold"]
        return SectionResult(key="problem", title=title, data=data, figures=figures,
                             status="ok" if ok else "failed",
                             message="" if ok else "the target is not an equilibrium on the manifold",
                             text=text)
    except Exception as exc:
        return SectionResult(key="problem", title=title, status="failed",
                             message=f"{type(exc).__name__}: {exc}")
