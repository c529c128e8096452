"""Checked claims: the common result type of ``proofs/`` and of the report's summary table."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["ClaimResult", "Status", "timed_check"]

Status = Literal["PASS", "FAIL", "NOT VERIFIED"]


@dataclass(frozen=True)
class ClaimResult:
    """One claim of the paper, checked.

    Attributes
    ----------
    id : str
        Stable identifier (e.g. ``"identity_10"``).
    statement : str
        The claim in words, in the paper's notation.
    method : str
        How it was checked (exact sympy arithmetic, interval bound, simulation with tolerance …).
    status : "PASS" | "FAIL" | "NOT VERIFIED"
    evidence : dict
        JSON-ready evidence (exact results as strings, numbers with their tolerances).
    margin : float or None
        By how much the claim holds (positive) or fails (negative), where that is a number;
        ``math.inf`` for exact identities.
    section : str
        Where the claim stands in the paper.
    duration_s : float
    """

    id: str
    statement: str
    method: str
    status: Status
    evidence: dict[str, Any] = field(default_factory=dict)
    margin: float | None = None
    section: str = ""
    duration_s: float = 0.0

    @property
    def passed(self) -> bool:
        """Whether ``status == "PASS"``."""
        return self.status == "PASS"

    def to_dict(self) -> dict[str, Any]:
        """The claim as JSON-ready data (the margin ∞ of an exact identity written ``"exact"``).

        Returns
        -------
        dict
            Keys ``id``, ``statement``, ``method``, ``section``, ``status``, ``margin``,
            ``evidence``, ``duration_s``.
        """
        m = self.margin
        if m is not None and math.isinf(m):
            m_out: Any = "exact"
        else:
            m_out = m
        return {
            "id": self.id,
            "statement": self.statement,
            "method": self.method,
            "section": self.section,
            "status": self.status,
            "margin": m_out,
            "evidence": self.evidence,
            "duration_s": round(self.duration_s, 6),
        }


def timed_check(
    claim_id: str, statement: str, method: str, section: str,
    body: Callable[[], tuple[bool, dict[str, Any], float | None]],
) -> ClaimResult:
    """Run ``body() -> (ok, evidence, margin)`` and wrap it; an exception becomes NOT VERIFIED.

    Parameters
    ----------
    claim_id : str
        The claim's id.
    statement : str
        The claim in words.
    method : str
        How it is checked.
    section : str
        Where it stands in the paper.
    body : callable
        ``body() -> (ok, evidence, margin)``.

    Returns
    -------
    ClaimResult
        PASS/FAIL from ``ok``, or NOT VERIFIED with the error when ``body`` raises.
    """
    t0 = time.perf_counter()
    try:
        ok, evidence, margin = body()
        status: Status = "PASS" if ok else "FAIL"
    except Exception as exc:  # a check that cannot run is reported, not raised
        ok, evidence, margin = False, {"error": f"{type(exc).__name__}: {exc}"}, None
        status = "NOT VERIFIED"
    return ClaimResult(
        id=claim_id, statement=statement, method=method, status=status, evidence=evidence,
        margin=margin, section=section, duration_s=time.perf_counter() - t0,
    )
