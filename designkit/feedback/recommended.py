"""``recommended_law``: the feedback designkit recommends for a problem.

For the drone (any u_max) it is the shipped synthesized structured C² law
(``designkit/data/drone_recommended_law.json``, synthesized at u_max = 1).  Its parameters act on
X = x̄/r, Y = ȳ/r, and (9) is invariant under (x̃, ỹ, t, u) ↦ (x̃/r, ỹ/r, t/r, u r), so the same θ
gives the law for every u_max with times scaled by r.  For any other problem whose feedback
subsystem has the same Lyapunov structure it is synthesized on demand.  The structural GAS
certificate (:mod:`designkit.feedback.gas`) is re-checked for the requested problem and stored
on the law.
"""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from typing import Any

from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import FeedbackLaw, law_from_dict
from designkit.feedback.synthesis import synthesize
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


def recommended_law(problem: Problem, **synthesis_options: Any) -> FeedbackLaw:
    """The recommended law for ``problem`` with its GAS certificate attached (module docstring).

    Drone-structured problems get the shipped law scaled to ``problem.u_max``; other problems are
    synthesized with :func:`designkit.feedback.synthesize` (``synthesis_options`` passed on).

    Parameters
    ----------
    problem : Problem
        The problem whose feedback system (9) the law stabilizes.
    **synthesis_options
        Keyword arguments of :func:`designkit.feedback.synthesize` (non-drone problems only).

    Returns
    -------
    FeedbackLaw
        The law, with the half-plane GAS certificate re-checked for ``problem`` in ``certificate``.

    Raises
    ------
    ValueError
        If ``problem`` is not a Problem, the synthesis fails, or the certificate does not check.
    """
    if not isinstance(problem, Problem):
        raise ValueError(f"problem must be a designkit Problem; got {type(problem).__name__}")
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
