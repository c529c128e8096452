"""The inputs of a report (and of every command): problem, feedback law and observer gain α,
resolved and validated.

:func:`resolve_problem` is the one ``--problem`` resolver of the CLI.  Every bad input is a
``ValueError`` with a one-line message (the CLI turns it into exit status 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import designkit.limits as _limits
from designkit.certificates.observer import best_alpha
from designkit.feedback.law import law_from_dict
from designkit.feedback.recommended import recommended_law
from designkit.observers.constant_gain import ConstantGainObserver, validate_alpha
from designkit.problems import load_problem
from designkit.problems.registry import BUILTIN_PROBLEMS
from designkit.systems import Problem

__all__ = ["AlphaChoice", "resolve_problem", "resolve_law", "resolve_design_law", "resolve_alpha",
           "designed_alpha", "LAW_ALIASES"]

#: names accepted by ``--law`` besides a path to a law JSON file and any registered law kind
LAW_ALIASES = {
    "paper": "maillot",
    "baseline": "smooth_step",
}


def resolve_problem(spec: str | Path, u_max: float | None = None) -> Problem:
    """``"drone"`` or the path of a TOML problem file → :class:`Problem` (the ``--problem`` option).

    Parameters
    ----------
    spec : str or Path
        ``"drone"`` (the paper's problem) or the path of a ``.toml`` problem file.
    u_max : float or None, optional
        The input bound u_max of the built-in drone (default 1); a problem file sets its own.

    Returns
    -------
    Problem
        The problem, validated by its constructor.

    Raises
    ------
    ValueError
        One line naming ``--problem`` (or ``--u-max``): an empty or unknown name, a path that is
        not a ``.toml`` file or does not exist, a file that cannot be read or parsed, a problem
        that fails validation, or ``u_max`` given with a problem file.
    """
    s = str(spec).strip()
    if not s:
        raise ValueError("--problem is empty: use 'drone' or the path of a .toml problem file")
    if s not in BUILTIN_PROBLEMS:
        path = Path(s)
        if path.suffix != ".toml":
            raise ValueError(f"--problem: unknown problem {s!r}: use one of "
                             f"{', '.join(BUILTIN_PROBLEMS)} or the path of a .toml problem file")
        if not path.is_file():
            raise ValueError(f"--problem: problem file not found: {s}")
        if u_max is not None:
            raise ValueError("--u-max applies only to the built-in drone; a problem file sets its "
                             "own bounds")
    try:
        return load_problem(s, u_max=u_max)
    except ModuleNotFoundError as exc:
        raise ValueError(f"--problem: cannot load {s!r}: TOML problem files are not supported by "
                         f"this designkit build ({exc})") from None
    except (OSError, KeyError, TypeError) as exc:
        raise ValueError(f"--problem: cannot load {s!r}: {type(exc).__name__}: {exc}") from None
    except ValueError as exc:
        raise ValueError(f"--problem: bad problem {s!r}: {exc}") from None


def resolve_law(spec: str | None, problem: Problem) -> tuple[Any, str]:
    """The feedback law named by ``--law`` and a sentence saying where it came from.

    Parameters
    ----------
    spec : str or None
        ``None`` or ``"recommended"``: :func:`designkit.feedback.recommended_law`.  A name: a
        registered law kind (``maillot``, ``smooth_step``, …) or an alias (``paper``,
        ``baseline``) with its default parameters at the problem's u_max.  A path ending in
        ``.json``: a law saved by ``FeedbackLaw.to_dict`` (e.g. by ``designkit synthesize --out``).
    problem : Problem
        The problem whose u_max the law must have.

    Returns
    -------
    tuple
        (the FeedbackLaw, a sentence saying where it came from).

    Raises
    ------
    ValueError
        One line: an unknown name, a missing or malformed law file, or a law whose u_max differs
        from the problem's.
    """
    u_max = problem.u_max
    if spec is None or spec == "recommended":
        return recommended_law(problem), "designkit.feedback.recommended_law (the default)"
    s = str(spec).strip()
    if s.endswith(".json"):
        path = Path(s)
        try:  # bounded size and nesting, UTF-8, no NaN: a file is data (designkit.limits)
            data = _limits.parse_json(_limits.read_user_text(path, "law file"), f"law file {s[:200]}")
        except FileNotFoundError:
            raise ValueError(f"law file not found: {s[:200]}") from None
        try:
            law = law_from_dict(data)
        except (TypeError, KeyError) as exc:
            raise ValueError(f"law file {s} does not describe a law: {exc}") from None
        except ValueError as exc:
            raise ValueError(f"law file {s}: {exc}") from None
        src = f"loaded from {s}"
    else:
        kind = LAW_ALIASES.get(s, s)
        try:
            law = law_from_dict({"kind": kind, "u_max": u_max, "params": {}})
        except ValueError as exc:
            msg = str(exc)
            if "unknown law kind" in msg:
                raise ValueError(f"unknown law {s!r}: use 'recommended', "
                                 f"{', '.join(sorted(LAW_ALIASES))}, a registered kind or a .json "
                                 f"file ({msg})") from None
            raise ValueError(f"--law {s}: {msg}") from None
        src = f"--law {s} (kind {kind!r}, default parameters)"
    if not math.isclose(law.u_max, u_max, rel_tol=1e-12):
        raise ValueError(f"the law has u_max = {law.u_max:g} but the problem has u_max = {u_max:g}")
    return law, src


def resolve_design_law(spec: str | None, problem: Problem) -> tuple[Any, str, str | None]:
    """Like :func:`resolve_law`, but a recommended law that cannot be designed is a reason, not an error.

    For a user's problem the feedback design is a step of the pipeline that may have no solution;
    the report then says so (which step, why) instead of refusing the input.  A law named or
    given as a file is still checked as input (a bad one raises).

    Parameters
    ----------
    spec : str or None
        ``--law`` (None or ``"recommended"``: the feedback design).
    problem : Problem
        The problem.

    Returns
    -------
    tuple
        (the law or None, where it came from, None or why no law exists).

    Raises
    ------
    ValueError
        For a named law or law file that is bad input (as :func:`resolve_law`).
    """
    if spec is None or spec == "recommended":
        try:
            return (*resolve_law(None, problem), None)
        except ValueError as exc:
            why = " ".join(str(exc).split())
            return None, "designkit.feedback.recommended_law (the default)", (
                f"no feedback law for {problem.name!r}: the feedback design has no solution: {why}")
    return (*resolve_law(spec, problem), None)


@dataclass(frozen=True)
class AlphaChoice:
    """The observer gain α of K′ = (α, 2, 0) used by the report, and why.

    Parameters
    ----------
    value : float or None
        α > 0; None when the observer is not a family K(α) (a designed fixed gain).
    source : str
        Where it came from (``"--alpha"`` or the function that recommended it).
    reason : str
        A sentence for the page.
    """

    value: float | None
    source: str
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """``{"value", "source", "reason"}``."""
        return {"value": self.value, "source": self.source, "reason": self.reason}


def _decay_rate(problem: Problem, alpha: float) -> float:
    """−max Re λ(A + u* B − K(α) C) for the paper's gain family."""
    M = ConstantGainObserver.paper(problem.system).error_matrix(problem.u_target, alpha)
    return -float(np.max(np.linalg.eigvals(M).real))


#: the recommender of α, named in ``certificate.json``'s ``inputs.alpha.source``
RECOMMENDER = "designkit.certificates.observer.best_alpha"


def resolve_alpha(problem: Problem, alpha: float | None) -> AlphaChoice:
    """α from ``--alpha``, else the observer certificates' recommendation.

    The recommendation is :func:`designkit.certificates.observer.best_alpha`: the maximizer α*
    of the decay rate −max Re λ(A + u*B − K(α)C) of the observer error at u = u*, rounded to 6
    significant digits.

    Parameters
    ----------
    problem : Problem
        The problem.
    alpha : float or None
        The ``--alpha`` option, or None for the recommendation.

    Returns
    -------
    AlphaChoice
        α with its source and a sentence saying why.

    Raises
    ------
    ValueError
        If ``alpha`` is not a positive finite number, or the recommendation is not one.
    """
    if alpha is not None:
        try:
            a = validate_alpha(float(alpha))
        except (TypeError, ValueError):
            raise ValueError(f"--alpha must be a positive finite number; got {alpha!r}") from None
        return AlphaChoice(a, "--alpha", f"α = {a:g} given on the command line.")
    value, _ = best_alpha(problem.system, problem.u_target)
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{RECOMMENDER} returned α = {value!r}, not a positive finite number; "
                         "give --alpha")
    v = float(f"{value:.6g}")
    reason = (f"α = {v:g}: the observer section's recommendation, the maximizer of the decay "
              f"rate of the observer error ε̇ = (A + uB − KC)ε at u = u* = {problem.u_target:g}.")
    if _decay_rate(problem, 1.1 * v) > _decay_rate(problem, v) * (1 + 1e-9):
        reason += (" Caution: the decay rate still grows beyond this α, so it is the end of the "
                   "search interval, not an interior maximizer.")
    return AlphaChoice(v, RECOMMENDER, reason)


def designed_alpha(problem: Problem, alpha: float | None, design: Any = None) -> AlphaChoice:
    """The α of a report whose observer is designed by LMI (:func:`designkit.observers.design_observer`).

    When the design has a gain family K(α) = K₀ + αK₁ (``design.family``), α tunes it: ``--alpha``
    when given, else the family's ``alpha_default`` (the α of a bounded range maximizing the
    certified decay rate at u*).  A fixed gain (no family) has no α.

    Parameters
    ----------
    problem : Problem
        The problem (not the drone).
    alpha : float or None
        ``--alpha``; must be None when the design has no family.
    design : ObserverDesign or None, optional
        The observer design (its ``family`` and ``family_reason``); None: no family.

    Returns
    -------
    AlphaChoice
        α with its source, or ``value=None`` with source ``"not applicable"`` and the reason.

    Raises
    ------
    ValueError
        If ``alpha`` is given for a fixed gain, or is not a positive finite number.
    """
    fam = getattr(design, "family", None) if getattr(design, "status", None) == "certified" else None
    if fam is not None:
        if alpha is not None:
            try:
                a = validate_alpha(float(alpha))
            except (TypeError, ValueError):
                raise ValueError(f"--alpha must be a positive finite number; got {alpha!r}") from None
            return AlphaChoice(a, "--alpha", f"α = {a:g} given on the command line; it tunes the "
                               "designed gain family K(α) = K₀ + αK₁.")
        a = validate_alpha(float(fam["alpha_default"]))
        return AlphaChoice(a, "designkit.observers.design_observer (the family's alpha_default)",
                           f"α = {a:g}: the member of the designed gain family K(α) = K₀ + αK₁ whose "
                           f"certified decay rate at u* = {problem.u_target:g} is the largest in the "
                           "searched range.")
    why = getattr(design, "family_reason", "") or ""
    if alpha is not None:
        raise ValueError("--alpha applies to the paper's gain family K(α) = (αI + A')C' (the drone) and "
                         f"to a designed family K(α) = K₀ + αK₁; the observer of {problem.name!r} is "
                         "designed by LMI as a fixed gain K with no α"
                         + (f" (no family: {why})" if why else ""))
    status = getattr(design, "status", None)
    if design is not None and status != "certified":
        return AlphaChoice(None, "not applicable",
                           f"no α: the observer design by LMI (designkit certify observer) is {status} "
                           "— no constant gain and no gain family K(α) exist for this problem")
    if (getattr(design, "details", None) or {}).get("gain_kind") == "input_affine":
        return AlphaChoice(None, "not applicable",
                           "no α: the observer designed by LMI is a gain affine in the input, "
                           "K(u) = K₀ + uK₁ (no constant gain exists), not a family K(α)")
    return AlphaChoice(None, "not applicable",
                       "no α: the observer is the gain K designed by LMI (designkit certify observer), "
                       "a fixed gain, not a family K(α)" + (f" — no family: {why}" if why else ""))
