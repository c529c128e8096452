"""Feedback laws for the feedback system (9): the ``FeedbackLaw`` type, built-in families, the
structured C² family and its IPOPT synthesis, the smooth bounded family for a target anywhere in
[u_min, u_max] (its LQR start, its general synthesis, the exact closed-loop Jacobian), the
recommended law, the time-optimal benchmark, the evaluation set."""

from designkit.feedback.gas import half_plane_gas_certificate
from designkit.feedback.law import FeedbackLaw, LawCheck, law_from_dict, load_law, register_law_kind, save_law
from designkit.feedback.laws import maillot_law, smooth_step_law
from designkit.feedback.linearization import closed_loop_jacobian
from designkit.feedback.recommended import recommended_law
from designkit.feedback.smooth_bounded import lqr_start, smooth_bounded_law
from designkit.feedback.structured import structured_law
from designkit.feedback.synthesis import SynthesisResult, synthesize
from designkit.feedback.time_optimal import TimeOptimalResult, brute_force_min_time, time_optimal

__all__ = [
    "FeedbackLaw",
    "LawCheck",
    "SynthesisResult",
    "TimeOptimalResult",
    "brute_force_min_time",
    "closed_loop_jacobian",
    "half_plane_gas_certificate",
    "law_from_dict",
    "load_law",
    "lqr_start",
    "maillot_law",
    "recommended_law",
    "register_law_kind",
    "save_law",
    "smooth_bounded_law",
    "smooth_step_law",
    "structured_law",
    "synthesize",
    "time_optimal",
]
