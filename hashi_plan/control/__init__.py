"""Feedback from the F/T sensors: their measuring chain (:mod:`~hashi_plan.control.sensor`),
where the readings come from (:mod:`~hashi_plan.control.sources`), each contact's force from
them (:mod:`~hashi_plan.control.estimator`), the squeeze controller
(:mod:`~hashi_plan.control.squeeze`), and the loop every backend runs it in
(:mod:`~hashi_plan.control.loop`)."""

from hashi_plan.control.estimator import ContactEstimate, estimate_contact
from hashi_plan.control.loop import SqueezeLoop
from hashi_plan.control.sources import (
    ForceTorqueSource,
    RecordedSource,
    SimulatedSource,
)
from hashi_plan.control.trace import ControlTrace

__all__ = [
    "ContactEstimate",
    "ControlTrace",
    "ForceTorqueSource",
    "RecordedSource",
    "SimulatedSource",
    "SqueezeLoop",
    "estimate_contact",
]
