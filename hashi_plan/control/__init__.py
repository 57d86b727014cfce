"""Feedback from the F/T sensors: where the readings come from
(:mod:`~hashi_plan.control.sources`) and each contact's force from them
(:mod:`~hashi_plan.control.estimator`); the squeeze controller builds on these."""

from hashi_plan.control.estimator import ContactEstimate, estimate_contact
from hashi_plan.control.sources import ForceTorqueSource, RecordedSource, replay_log

__all__ = [
    "ContactEstimate",
    "ForceTorqueSource",
    "RecordedSource",
    "estimate_contact",
    "replay_log",
]
