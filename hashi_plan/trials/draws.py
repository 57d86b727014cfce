"""What the world is in a trial: the item's true parameters and pose, drawn around the
planner's belief.

The planner knows the robot exactly and the food only roughly. A trial plans from the belief
(the item file) and runs the plan on an item whose friction, mass and contact stiffness are
the belief's times a factor, resting a few millimetres and degrees off where the plan expects
it (the issue's ranges, :data:`RANGES`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan

#: The draws' ranges, each uniform: scale factors on the belief [1], the position offset in
#: x and y [m], the yaw offset [rad].
RANGES = {
    "friction": (0.4, 1.3),
    "mass": (0.8, 1.2),
    "stiffness": (0.5, 1.5),
    "offset": (-0.003, 0.003),
    "yaw": (-np.radians(10.0), np.radians(10.0)),
}


@dataclass(frozen=True)
class TrialDraw:
    """One trial's world.

    Attributes:
        friction, mass, stiffness: the true value over the belief's [1].
        offset: where the item rests, from where the plan expects it, world x and y [m].
        yaw: its turn about the world z axis from the plan's [rad].
        seed: the seed of the trial's sensor noise.
    """

    friction: float = 1.0
    mass: float = 1.0
    stiffness: float = 1.0
    offset: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0
    seed: int = 0


def draw_trials(n: int, seed: int) -> list[TrialDraw]:
    """``n`` draws from :data:`RANGES`, reproducible from ``seed``.

    Raises:
        InputError: ``n`` not a whole number >= 1, or ``seed`` not a whole number >= 0.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"the number of trials must be a whole number >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"the seed must be a whole number >= 0, got {seed!r}")
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n):
        values = {name: rng.uniform(*RANGES[name]) for name in ("friction", "mass", "stiffness")}
        offset = tuple(float(v) for v in rng.uniform(*RANGES["offset"], size=2))
        yaw = float(rng.uniform(*RANGES["yaw"]))
        noise_seed = int(rng.integers(2**31))
        draws.append(TrialDraw(**values, offset=offset, yaw=yaw, seed=noise_seed))
    return draws


def true_item(item: Item, draw: TrialDraw) -> Item:
    """``item`` as it is in the world of ``draw``: friction, mass (and inertia) and contact
    stiffness scaled, as :func:`true_plan` scales the plan's copy of it."""
    return dataclasses.replace(
        item,
        friction=item.friction * draw.friction,
        mass=item.mass * draw.mass,
        inertia=tuple(moment * draw.mass for moment in item.inertia),
        contact_stiffness=item.contact_stiffness * draw.stiffness,
    )


def true_plan(plan: Plan, draw: TrialDraw) -> Plan:
    """``plan`` as the simulation of the true world reads it: its item's friction, mass
    (and inertia) and contact stiffness scaled, and the item resting offset and turned. Only
    the simulation's scene and start read it; the trial judges against ``plan`` itself."""
    item = dict(plan.item)
    item["friction"] = item["friction"] * draw.friction
    item["mass"] = item["mass"] * draw.mass
    item["inertia"] = [moment * draw.mass for moment in item["inertia"]]
    item["contact_stiffness"] = item["contact_stiffness"] * draw.stiffness
    shift = np.array([draw.offset[0], draw.offset[1], 0.0])
    turn = Rotation.from_euler("z", draw.yaw)
    quaternions = (turn * Rotation.from_quat(plan.object_quaternion, scalar_first=True)).as_quat(
        scalar_first=True
    )
    return dataclasses.replace(
        plan,
        item=item,
        object_position=plan.object_position + shift,
        object_quaternion=quaternions,
    )
