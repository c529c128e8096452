"""Feedback laws for the feedback system (9): the ``FeedbackLaw`` type, built-in families, the
structured C² family and its IPOPT synthesis, the recommended law, the time-optimal benchmark,
the evaluation set."""

from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import FeedbackLaw, LawCheck, law_from_dict, load_law, register_law_kind, save_law
from designkit.feedback.laws import maillot_law, smooth_step_law
from designkit.feedback.recommended import recommended_law
from designkit.feedback.structured import structured_law
from designkit.feedback.synthesis import SynthesisResult, synthesize
from designkit.feedback.time_optimal import TimeOptimalResult, brute_force_min_time, time_optimal

__all__ = [
    "FeedbackLaw",
    "LawCheck",
    "SynthesisResult",
    "TimeOptimalResult",
    "brute_force_min_time",
    "half_plane_gas_certificate",
    "law_from_dict",
    "load_law",
    "maillot_law",
    "recommended_law",
    "register_law_kind",
    "save_law",
    "smooth_step_law",
    "structured_law",
    "synthesize",
    "time_optimal",
]
