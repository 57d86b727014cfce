"""The planning service for non-Python callers: ``hashi-plan serve``
(:mod:`~hashi_plan.service.server`)."""

from hashi_plan.service.server import PlanningService, make_server

__all__ = ["PlanningService", "make_server"]
