"""Moved to :mod:`hashi_plan.primitives.flip.solve` (a deprecated alias)."""

from hashi_plan.ocp import moved
from hashi_plan.primitives.flip.solve import plan_flip

moved(__name__, "hashi_plan.primitives.flip.solve")

__all__ = ["plan_flip"]
