"""Moved to :mod:`hashi_plan.primitives.roll.solve` (a deprecated alias)."""

from hashi_plan.ocp import moved
from hashi_plan.primitives.roll.solve import plan_roll

moved(__name__, "hashi_plan.primitives.roll.solve")

__all__ = ["plan_roll"]
