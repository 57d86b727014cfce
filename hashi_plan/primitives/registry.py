"""The manipulation primitives by name: what each takes and how it is planned.

Task files (:mod:`hashi_plan.tasks`), ``hashi-plan plan`` and ``hashi-plan run`` and
:meth:`hashi_plan.planner.Planner.plan` look a primitive up here; a new primitive is one more
:class:`Primitive` in :data:`PRIMITIVES` (beside its package, its phases in
:mod:`hashi_plan.plan.phases`, its re-check and its command line options in
:data:`hashi_plan.cli.plan.COMMANDS`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hashi_plan.errors import InputError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.flip.solve import plan_flip
from hashi_plan.primitives.grasp.problem import GraspOptions
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.primitives.roll.problem import RollOptions
from hashi_plan.primitives.roll.solve import plan_roll
from hashi_plan.robot.model import Robot


@dataclass(frozen=True)
class Primitive:
    """One manipulation primitive.

    Attributes:
        name: its name in task files and on the command line.
        options: its options class (each holds the grasp it starts from, or is the grasp's).
        request: what a call needs beside the item and the options, with the unit of each
            (the roll's turn [rad] and axis); ``plan`` may take more, optional (a grasp's
            ``warm_start``, a roll's ``grasp`` to start from).
        plan: ``plan(robot, item, options, **request) -> Plan``.
        summary: one line.
    """

    name: str
    options: type
    request: tuple[tuple[str, str], ...]
    plan: Callable[..., Plan]
    summary: str

    def grasp_options(self, options: Any) -> GraspOptions:
        """The options of the grasp this primitive's plan starts with."""
        return options if isinstance(options, GraspOptions) else options.grasp


def _roll(
    robot: Robot,
    item: Item,
    options: RollOptions,
    *,
    angle: float,
    axis: str,
    grasp: Plan | None = None,
) -> Plan:
    return plan_roll(robot, item, angle, axis, grasp=grasp, options=options)


PRIMITIVES: dict[str, Primitive] = {
    primitive.name: primitive
    for primitive in (
        Primitive(
            "grasp",
            GraspOptions,
            (),
            plan_grasp,
            "approach, close, squeeze and lift the item; optionally the paper's transport",
        ),
        Primitive(
            "roll",
            RollOptions,
            (("angle", "rad"), ("axis", "y or z")),
            _roll,
            "grasp and lift the item, then roll it between the socks about a gripper axis",
        ),
        Primitive(
            "flip",
            FlipOptions,
            (),
            plan_flip,
            "grasp the item and turn it over on the support, then release or hold it",
        ),
    )
}


def primitive(name: str) -> Primitive:
    """The primitive called ``name``.

    Raises:
        InputError: no primitive has that name (the message lists them).
    """
    if name not in PRIMITIVES:
        raise InputError(f"unknown primitive {name!r}; valid: {sorted(PRIMITIVES)}")
    return PRIMITIVES[name]
