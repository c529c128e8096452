"""Feedback laws for the feedback system (9): the ``FeedbackLaw`` type and built-in families."""

from designkit.feedback.law import FeedbackLaw, LawCheck, law_from_dict, register_law_kind
from designkit.feedback.laws import maillot_law, smooth_step_law

__all__ = [
    "FeedbackLaw",
    "LawCheck",
    "law_from_dict",
    "register_law_kind",
    "maillot_law",
    "smooth_step_law",
]
