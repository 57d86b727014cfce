"""Moved to :mod:`hashi_plan.primitives.grasp.problem` (a deprecated alias)."""

from hashi_plan.ocp import moved
from hashi_plan.primitives.grasp.problem import GraspOptions, build_grasp

moved(__name__, "hashi_plan.primitives.grasp.problem")

__all__ = ["GraspOptions", "build_grasp"]
