"""Moved to :mod:`hashi_plan.primitives.grasp.solve` (a deprecated alias)."""

from hashi_plan.ocp import moved
from hashi_plan.primitives.grasp.solve import plan_grasp, solve_grasp

moved(__name__, "hashi_plan.primitives.grasp.solve")

__all__ = ["plan_grasp", "solve_grasp"]
