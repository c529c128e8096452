"""Resolve a ``--problem`` argument: a built-in name (``drone``, ``rotor``, ``oscillator``) or a TOML file."""

from __future__ import annotations

from pathlib import Path

from designkit.problems.drone import drone
from designkit.problems.oscillator import oscillator
from designkit.problems.rotor import rotor
from designkit.problems.toml_problem import load_toml_problem
from designkit.systems import Problem

__all__ = ["load_problem", "BUILTIN_PROBLEMS"]

#: the names ``--problem`` accepts besides a ``.toml`` path
BUILTIN_PROBLEMS = ("drone", "rotor", "oscillator")


def load_problem(spec: str | Path = "drone", u_max: float | None = None) -> Problem:
    """Resolve a ``--problem`` argument: a built-in problem or the path of a TOML file.

    Parameters
    ----------
    spec : str or Path, optional
        ``"drone"`` (the paper's problem), ``"rotor"`` (Brivadis & Sacchelli's rotor,
        :func:`designkit.problems.rotor.rotor`), ``"oscillator"`` (Brivadis & Sacchelli's
        oscillator with the norm output, :func:`designkit.problems.oscillator.oscillator`) or the
        path of a ``.toml`` problem file.
    u_max : float, optional
        The drone's turning-rate bound u_max > 0 (default 1); ignored for a problem file, whose
        bounds are in the file, for the rotor (u ∈ [−2, 2]) and for the oscillator (u ∈ [−10, 10]).

    Returns
    -------
    Problem
        The resolved problem.

    Raises
    ------
    ValueError
        If ``spec`` is neither a built-in name nor a ``.toml`` path, if ``u_max`` is not a positive
        finite number, or if the file is malformed (see :func:`load_toml_problem`).
    FileNotFoundError
        If the problem file does not exist.
    """
    s = str(spec)
    if s == "drone":
        return drone(1.0 if u_max is None else u_max)
    if s == "rotor":
        return rotor()
    if s == "oscillator":
        return oscillator()
    path = Path(s)
    if path.suffix == ".toml":
        return load_toml_problem(path)
    raise ValueError(f"unknown problem {s!r}: use 'drone', 'rotor', 'oscillator' or the path of a .toml "
                     "problem file")
