"""Moved to :mod:`hashi_plan.primitives.flip.problem` (a deprecated alias)."""

from hashi_plan.ocp import moved
from hashi_plan.primitives.flip.problem import FlipOptions

moved(__name__, "hashi_plan.primitives.flip.problem")

__all__ = ["FlipOptions"]
