"""``recommended_law``: the feedback designkit recommends for a problem.

For the drone (any u_max) it is the shipped synthesized structured C² law
(``designkit/data/drone_recommended_law.json``, synthesized at u_max = 1).  Its parameters act on
X = x̄/r, Y = ȳ/r, and (9) is invariant under (x̃, ỹ, t, u) ↦ (x̃/r, ỹ/r, t/r, u r), so the same θ
gives the law for every u_max with times scaled by r.  For any other problem whose feedback
subsystem has the same Lyapunov structure it is synthesized on demand.  The structural GAS
certificate (:mod:`designkit.feedback.gas`) is re-checked for the requested problem and stored
on the law.

Any other problem with a planar closed feedback subsystem gets the smooth bounded family of
:mod:`designkit.feedback.smooth_bounded` trained by :func:`designkit.feedback.synthesize` from
its LQR start (``train=False``: the LQR start itself); the law then carries, as ``certificate``,
the exact Jacobian test of :func:`designkit.feedback.linearization.local_stability` (kind
``"local"``).  Its region of attraction is certified above this layer, by
:func:`designkit.certificates.region.certify_law_region`, which callers store on the law with
``dataclasses.replace(law, certificate=cert.to_dict())``.
"""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from typing import Any

from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import FeedbackLaw, law_from_dict
from designkit.feedback.linearization import local_stability
from designkit.feedback.smooth_bounded import lqr_start, smooth_bounded_law
from designkit.feedback.subsystem import feedback_subsystem
from designkit.feedback.synthesis import has_half_plane_structure, synthesize
from designkit.feedback.time_optimal import _drone_like
from designkit.systems import Problem

__all__ = ["recommended_law", "shipped_law_data", "SHIPPED_LAW_FILE"]

SHIPPED_LAW_FILE = "drone_recommended_law.json"


def shipped_law_data() -> dict[str, Any]:
    """The JSON description of the shipped law (θ, training set, synthesis record).

    Returns
    -------
    dict
        The parsed ``designkit/data/drone_recommended_law.json``.

    Raises
    ------
    ValueError
        If the file is missing, is not JSON, or does not hold a JSON object.
    """
    try:
        text = resources.files("designkit").joinpath("data", SHIPPED_LAW_FILE).read_text(encoding="utf-8")
        data = json.loads(text)
    except (FileNotFoundError, json.JSONDecodeError) as exc:
        raise ValueError(f"the shipped law designkit/data/{SHIPPED_LAW_FILE} cannot be read: {exc}") from exc
    if not isinstance(data, dict):
        raise ValueError(f"designkit/data/{SHIPPED_LAW_FILE} must hold a JSON object")
    return data


def _is_drone_like(problem: Problem) -> bool:
    """Whether the feedback subsystem of ``problem`` has the drone's structure (time_optimal's test)."""
    try:
        _drone_like(problem)
    except ValueError:
        return False
    return True


def recommended_law(problem: Problem, train: bool = True, **synthesis_options: Any) -> FeedbackLaw:
    """The recommended law for ``problem`` with its certificate attached (module docstring).

    Drone-structured problems get the shipped law scaled to ``problem.u_max``; other problems
    with the half-plane structure are synthesized in the structured family; every other planar
    closed problem gets the smooth bounded family (trained, or its LQR start with
    ``train=False``).

    Parameters
    ----------
    problem : Problem
        The problem whose feedback system (9) the law stabilizes.
    train : bool
        General path only: train the family with IPOPT (True) or return the LQR start (False).
    **synthesis_options
        Keyword arguments of :func:`designkit.feedback.synthesize` (non-drone problems only).

    Returns
    -------
    FeedbackLaw
        The law; for the half-plane structure with the GAS certificate re-checked for
        ``problem`` in ``certificate``, otherwise with the exact local (Jacobian) test there
        (``{"kind": "local", "ok": …}``).  A failed training keeps the LQR start, recorded
        in ``certificate["synthesis"]``.

    Raises
    ------
    ValueError
        If ``problem`` is not a Problem, its feedback coordinates are not a closed planar
        subsystem ("not applicable: …"), the half-plane synthesis fails, or its certificate
        does not check.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
    try:
        feedback_subsystem(problem)
    except ValueError as exc:
        raise ValueError(f"not applicable: the feedback coordinates are not a closed planar subsystem "
                         f"({exc})") from None
    if not has_half_plane_structure(problem):
        if train:
            res = synthesize(problem, **synthesis_options)
            law = res.law
            record = {"status": res.status, "message": res.message, "cost_start": res.cost_start,
                      "cost": res.cost, "start": (res.start or {}).get("message")}
        else:
            theta, start = lqr_start(problem)
            law = smooth_bounded_law(problem, theta)
            record = {"status": "untrained", "message": "the LQR start in the family (train=False)",
                      "start": start["message"]}
        loc = local_stability(problem, law)
        cert = {"kind": "local", "ok": bool(loc["exponential"]), "message": loc["message"], "local": loc,
                "synthesis": record}
        return dataclasses.replace(law, name=f"designkit recommended ({law.name})", certificate=cert)
    if _is_drone_like(problem):
        data = dict(shipped_law_data())
        data["u_max"] = problem.u_max
        data["certificate"] = None
        law = dataclasses.replace(
            law_from_dict(data), name="designkit recommended (synthesized C² structured law)"
        )
    else:
        res = synthesize(problem, **synthesis_options)
        if not res.ok:
            raise ValueError(f"synthesis for problem {problem.name!r} failed: {res.status}: {res.message}")
        law = res.law
    cert = half_plane_gas_certificate(problem, law)
    if not cert["ok"]:
        raise ValueError(f"the recommended law's GAS certificate does not check for {problem.name!r}: "
                         f"{cert['message']}")
    return dataclasses.replace(law, certificate=cert)
