"""The inputs of a report: problem, feedback law and observer gain α, resolved and validated.

Every bad input is a ``ValueError`` with a one-line message (the CLI turns it into exit status 2).
"""

from __future__ import annotations

import importlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from designkit.systems import Problem

__all__ = ["AlphaChoice", "resolve_problem", "resolve_law", "resolve_alpha", "LAW_ALIASES",
           "decay_rate_maximizer"]

BUILTIN_PROBLEMS = ("drone",)

#: names accepted by ``--law`` besides a path to a law JSON file and any registered law kind
LAW_ALIASES = {
    "paper": "maillot",
    "baseline": "smooth_step",
}


def resolve_problem(spec: str | Path) -> Problem:
    """``"drone"`` or the path of a TOML problem file → :class:`Problem`."""
    from designkit.problems import load_problem

    s = str(spec).strip()
    if not s:
        raise ValueError("--problem is empty: use 'drone' or the path of a .toml problem file")
    if s not in BUILTIN_PROBLEMS:
        path = Path(s)
        if path.suffix != ".toml":
            raise ValueError(f"unknown problem {s!r}: use one of {', '.join(BUILTIN_PROBLEMS)} "
                             "or the path of a .toml problem file")
        if not path.is_file():
            raise ValueError(f"problem file not found: {s}")
    try:
        return load_problem(s)
    except ModuleNotFoundError as exc:
        raise ValueError(f"cannot load {s!r}: TOML problem files are not supported by this "
                         f"designkit build ({exc})") from None
    except (OSError, KeyError, TypeError) as exc:
        raise ValueError(f"cannot load problem {s!r}: {type(exc).__name__}: {exc}") from None
    except ValueError as exc:
        raise ValueError(f"bad problem {s!r}: {exc}") from None


def resolve_law(spec: str | None, problem: Problem) -> tuple[Any, str]:
    """The feedback law named by ``--law`` and a sentence saying where it came from.

    ``None`` or ``"recommended"``: ``designkit.feedback.recommended_law(problem)`` (falls back to
    the paper's law ``maillot_law(problem)`` while that function does not exist).  A name: a
    registered law kind (``maillot``, ``smooth_step``, …) or an alias (``paper``, ``baseline``)
    with its default parameters at the problem's u_max.  A path ending in ``.json``: a law saved by
    ``FeedbackLaw.to_dict`` (e.g. by ``designkit synthesize --out``).
    """
    from designkit import feedback
    from designkit.feedback.law import law_from_dict

    u_max = problem.u_max
    if spec is None or spec == "recommended":
        fn = getattr(feedback, "recommended_law", None)
        if fn is not None:
            return fn(problem), "designkit.feedback.recommended_law (the default)"
        return (feedback.maillot_law(problem),
                "the paper's law: designkit.feedback.recommended_law is not built yet, so the "
                "default falls back to designkit.feedback.maillot_law")
    s = str(spec).strip()
    if s.endswith(".json"):
        path = Path(s)
        if not path.is_file():
            raise ValueError(f"law file not found: {s}")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"law file {s} is not valid JSON: {exc}") from None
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


@dataclass(frozen=True)
class AlphaChoice:
    """The observer gain α of K′ = (α, 2, 0) used by the report, and why."""

    value: float
    source: str
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"value": self.value, "source": self.source, "reason": self.reason}


def decay_rate_maximizer(problem: Problem, lo: float = 1e-3, hi: float = 100.0) -> tuple[float, float]:
    """α maximizing −max Re λ(A + u* B − K(α) C) with K = (αI + A′)C′, and that decay rate.

    For a single input the LMI decay rate equals minus the spectral abscissa, so this is the
    observer section's recommendation computed directly (scalar bounded minimization on a log
    scale after a coarse scan, to stay in the right basin).
    """
    from scipy.optimize import minimize_scalar

    from designkit.observers import observer_error_matrix, paper_gain

    sysm = problem.system
    u = problem.u_target

    def absc(log_a: float) -> float:
        M = observer_error_matrix(sysm, paper_gain(sysm, math.exp(log_a)), u)
        return float(np.max(np.linalg.eigvals(M).real))

    grid = np.linspace(math.log(lo), math.log(hi), 121)
    vals = [absc(g) for g in grid]
    i = int(np.argmin(vals))
    a_lo, a_hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(absc, bounds=(a_lo, a_hi), method="bounded", options={"xatol": 1e-10})
    best = float(f"{math.exp(res.x):.6g}")
    return best, -absc(math.log(best))


def _decay_rate(problem: Problem, alpha: float) -> float:
    """−max Re λ(A + u* B − K(α) C) for the paper's gain family."""
    from designkit.observers import observer_error_matrix, paper_gain

    M = observer_error_matrix(problem.system, paper_gain(problem.system, alpha), problem.u_target)
    return -float(np.max(np.linalg.eigvals(M).real))


_RECOMMENDERS = (
    ("designkit.certificates.observer", "recommended_alpha"),
    ("designkit.certificates", "recommended_alpha"),
    ("designkit.certificates.observer", "best_alpha"),
)


def _call_recommender(fn: Any, problem: Problem) -> float:
    """Call an α recommender that takes ``problem`` or ``system`` (and maybe the input ``u``)."""
    import inspect

    params = inspect.signature(fn).parameters
    kwargs: dict[str, Any] = {}
    if "problem" in params:
        kwargs["problem"] = problem
    elif "system" in params:
        kwargs["system"] = problem.system
        if "u" in params:
            kwargs["u"] = problem.u_target
    else:
        raise TypeError(f"{fn.__name__} takes neither 'problem' nor 'system'")
    got = fn(**kwargs)
    return float(got[0] if isinstance(got, tuple) else getattr(got, "alpha", got))


def resolve_alpha(problem: Problem, alpha: float | None) -> AlphaChoice:
    """α from ``--alpha``, else the observer section's recommendation, else computed here."""
    if alpha is not None:
        try:
            a = float(alpha)
        except (TypeError, ValueError):
            raise ValueError(f"--alpha must be a positive finite number; got {alpha!r}") from None
        if not math.isfinite(a) or a <= 0:
            raise ValueError(f"--alpha must be a positive finite number; got {alpha!r}")
        return AlphaChoice(a, "--alpha", f"α = {a:g} given on the command line.")
    problems: list[str] = []
    for module, name in _RECOMMENDERS:
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        fn = getattr(mod, name, None)
        if fn is None:
            continue
        try:
            value = _call_recommender(fn, problem)
        except Exception as exc:  # a recommender under construction must not stop the report
            problems.append(f"{module}.{name} failed ({type(exc).__name__}: {exc})")
            continue
        if math.isfinite(value) and value > 0:
            v = float(f"{value:.6g}")
            reason = (f"α = {v:g}: the observer section's recommendation, the maximizer of the decay "
                      f"rate of the observer error ε̇ = (A + uB − KC)ε at u = u* = {problem.u_target:g}.")
            if _decay_rate(problem, 1.1 * v) > _decay_rate(problem, v) * (1 + 1e-9):
                reason += (" Caution: the decay rate still grows beyond this α, so it is the end of the "
                           "search interval, not an interior maximizer.")
            return AlphaChoice(v, f"{module}.{name}", reason)
        problems.append(f"{module}.{name} returned {value!r}")
    best, rate = decay_rate_maximizer(problem)
    why = ("; ".join(problems) if problems else "the observer section exposes no recommendation")
    return AlphaChoice(best, "designkit.report.inputs.decay_rate_maximizer",
                       f"α = {best:g}: maximizer of the decay rate {rate:.6g} of the observer "
                       f"error at u = u* = {problem.u_target:g} (−max Re λ(A + u*B − KC), which "
                       f"equals the one-input LMI decay rate), computed by the report because {why}.")
