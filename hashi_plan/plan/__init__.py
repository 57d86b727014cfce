"""Plan files: the schema, reading and writing, and an independent re-check of every limit."""

from hashi_plan.plan.schema import SCHEMA, Plan, PlanFileError, StickTrajectory, load_plan

__all__ = ["SCHEMA", "Plan", "PlanFileError", "StickTrajectory", "load_plan"]
