"""hashi-plan: optimisation-based in-hand manipulation planning for the HASHI chopstick gripper."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hashi_plan.errors import HashiPlanError, LimitError

__version__ = "0.1.0"

if TYPE_CHECKING:
    from hashi_plan.container import Container
    from hashi_plan.items import Item, load_item
    from hashi_plan.planner import Planner
    from hashi_plan.primitives.flip.problem import FlipOptions
    from hashi_plan.primitives.grasp.options import GraspOptions
    from hashi_plan.primitives.push.problem import PushOptions
    from hashi_plan.primitives.roll.problem import RollOptions
    from hashi_plan.rack import Rack
    from hashi_plan.robot.model import Robot, load_robot

#: What ``hashi_plan.X`` loads on first use, and from where: the robot's models, SciPy and
#: CasADi take most of a second to import, which ``hashi-plan --help`` should not wait for.
_LAZY = {
    "Robot": "hashi_plan.robot.model",
    "load_robot": "hashi_plan.robot.model",
    "Planner": "hashi_plan.planner",
    "GraspOptions": "hashi_plan.primitives.grasp.problem",
    "PushOptions": "hashi_plan.primitives.push.problem",
    "RollOptions": "hashi_plan.primitives.roll.problem",
    "FlipOptions": "hashi_plan.primitives.flip.problem",
    "Container": "hashi_plan.container",
    "Item": "hashi_plan.items",
    "Rack": "hashi_plan.rack",
    "load_item": "hashi_plan.items",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'hashi_plan' has no attribute {name!r}")


__all__ = [
    "Container",
    "FlipOptions",
    "GraspOptions",
    "HashiPlanError",
    "Item",
    "LimitError",
    "Planner",
    "PushOptions",
    "Rack",
    "Robot",
    "RollOptions",
    "__version__",
    "load_item",
    "load_robot",
]
