"""Planners that misbehave on purpose, for the batch's tests: importable by a pool's spawned
workers (the tests' folder is on their ``sys.path``, as on the parent's)."""

from __future__ import annotations

import os

from hashi_plan.planner import Planner


class MisbehavingPlanner(Planner):
    """A planner whose worker dies on the item named ``"crash"`` (as a segfault in a solver's
    C++ would end it), raises an error no planner should on ``"bug"``, and plans the rest."""

    def __reduce__(self):
        return (MisbehavingPlanner, ())

    def plan(self, kind, item, options=None, **request):
        if getattr(item, "name", None) == "crash":
            os._exit(3)
        if getattr(item, "name", None) == "bug":
            raise RuntimeError("a bug in the planner")
        return super().plan(kind, item, options, **request)
