"""Feedback from the F/T sensors: their measuring chain (:mod:`~hashi_plan.control.sensor`),
where the readings come from (:mod:`~hashi_plan.control.sources`), each contact's force from
them (:mod:`~hashi_plan.control.estimator`), and the squeeze controller
(:mod:`~hashi_plan.control.squeeze`)."""

from hashi_plan.control.estimator import ContactEstimate, estimate_contact
from hashi_plan.control.sources import ForceTorqueSource, RecordedSource, replay_log

__all__ = [
    "ContactEstimate",
    "ForceTorqueSource",
    "RecordedSource",
    "estimate_contact",
    "replay_log",
]
