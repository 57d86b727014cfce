"""The manipulation primitives by name: what each takes and how it is planned.

Task files (:mod:`hashi_plan.tasks`), ``hashi-plan plan`` and ``hashi-plan run`` and
:meth:`hashi_plan.planner.Planner.plan` look a primitive up here; a new primitive is one more
:class:`Primitive` in :data:`PRIMITIVES` (beside its package, its phases in
:mod:`hashi_plan.plan.phases`, its re-check and its command line options in
:data:`hashi_plan.cli.plan.COMMANDS`).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from hashi_plan.errors import InputError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.push.problem import PushOptions
from hashi_plan.primitives.roll.problem import RollOptions
from hashi_plan.robot.model import Robot


@dataclass(frozen=True)
class Primitive:
    """One manipulation primitive.

    Attributes:
        name: its name in task files and on the command line.
        options: its options class (each holds the grasp it starts from, or is the grasp's).
        request: what a call needs beside the item and the options, with the unit of each
            (the roll's turn [rad] and axis); :meth:`plan` may take more, optional (a grasp's
            ``warm_start``, a roll's ``grasp`` to start from).
        entry: its planner, ``"module:function"`` taking ``(robot, item, options, **request)``
            and returning a :class:`~hashi_plan.plan.Plan`; imported on first use, so that a
            grasp does not import the flip's integrators.
        summary: one line.
    """

    name: str
    options: type
    request: tuple[tuple[str, str], ...]
    entry: str
    summary: str

    def plan(self, robot: Robot, item: Item, options: Any, **request: Any) -> Plan:
        """Plan this primitive of ``item`` with ``options`` and the ``request``."""
        module, function = self.entry.split(":")
        planner = getattr(importlib.import_module(module), function)
        return planner(robot, item, options, **request)

    def grasp_options(self, options: Any) -> GraspOptions:
        """The options of the grasp this primitive's plan starts with."""
        return options if isinstance(options, GraspOptions) else options.grasp


PRIMITIVES: dict[str, Primitive] = {
    primitive.name: primitive
    for primitive in (
        Primitive(
            "grasp",
            GraspOptions,
            (),
            "hashi_plan.primitives.grasp.solve:plan_grasp",
            "approach, close, squeeze and lift the item; optionally the paper's transport",
        ),
        Primitive(
            "lift",
            GraspOptions,
            (),
            "hashi_plan.primitives.grasp.solve:plan_lift",
            "the large-object lift: from a rack, the item resting on the lower stick's shaft",
        ),
        Primitive(
            "roll",
            RollOptions,
            (("angle", "rad"), ("axis", "y or z")),
            "hashi_plan.primitives.roll.solve:roll_request",
            "grasp and lift the item, then roll it between the socks about a gripper axis",
        ),
        Primitive(
            "flip",
            FlipOptions,
            (),
            "hashi_plan.primitives.flip.solve:plan_flip",
            "grasp the item and turn it over on the support, then release or hold it",
        ),
        Primitive(
            "push",
            PushOptions,
            (("distance", "m"),),
            "hashi_plan.primitives.push.solve:plan_push",
            "push the item across the support with one sock, the arm carrying the gripper",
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
