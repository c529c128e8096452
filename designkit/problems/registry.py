"""Resolve a ``--problem`` argument: a built-in name or a TOML file."""

from __future__ import annotations

from pathlib import Path

from designkit.problems.drone import drone
from designkit.problems.toml_problem import load_toml_problem
from designkit.systems import Problem

__all__ = ["load_problem"]


def load_problem(spec: str | Path = "drone", u_max: float | None = None) -> Problem:
    """Return the problem named ``spec`` ("drone") or loaded from the TOML file at ``spec``."""
    s = str(spec)
    if s == "drone":
        return drone(1.0 if u_max is None else u_max)
    path = Path(s)
    if path.suffix == ".toml":
        return load_toml_problem(path)
    raise ValueError(f"unknown problem {s!r}: use 'drone' or the path of a .toml problem file")
