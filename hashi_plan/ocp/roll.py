"""Moved to :mod:`hashi_plan.primitives.roll.problem` (a deprecated alias)."""

from hashi_plan.ocp import moved
from hashi_plan.primitives.roll.problem import RollOptions

moved(__name__, "hashi_plan.primitives.roll.problem")

__all__ = ["RollOptions"]
