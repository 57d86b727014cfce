"""Feedback from the F/T sensors: the contact estimator
(:mod:`~hashi_plan.control.estimator`); the squeeze controller builds on it."""

from hashi_plan.control.estimator import ContactEstimate, estimate_contact

__all__ = ["ContactEstimate", "estimate_contact"]
