"""The lift's shelf: stick 0 carrying the item on its shaft, and where that puts the grasp.

The quarter-turned gripper's lower rod lies along the gripper's z axis under the item's lower
face, its sock past the item's far side; the contact is on the rod's cylinder, ``along`` up
from the tip (:func:`~hashi_plan.primitives.core.stick_model.shaft_stick_function`).
:func:`~hashi_plan.primitives.core.scene.make_scene` places the grasp with these.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from hashi_plan.errors import PlanningError
from hashi_plan.items import Item
from hashi_plan.rack import Rack
from hashi_plan.robot.geometry import Geometry, rod_bending_stiffness

if TYPE_CHECKING:  # for the annotations only: the scene imports this module
    from hashi_plan.primitives.core.scene import Contact


@dataclass(frozen=True)
class Shelf:
    """Stick 0 carries the item on its shaft (the lift): the quarter-turned gripper's lower
    rod lies along the gripper's z axis under the item, its sock past the item's far side.

    Attributes:
        pivot_x: stick 0's pivot on the gripper's x axis [m]: the rod lies along z there, so
            the grasp centre is placed for the item's lower face to rest on it.
        geometry: the robot's (the rod's radius, length and stiffness).
        margin: how far past the item's far side the sock stays [m].
        load: what the shelf takes up before the lift [N]: the item's weight and the upper
            stick's least squeeze. The arm first raises the gripper by this load over the
            contact's compliance (:func:`shelf_compliance`), the item still on the rack,
            denting onto the shelf as the rod bends under it; then the lift.
        take_up_time: how long that takes [s].
    """

    pivot_x: float
    geometry: Geometry
    margin: float
    load: float = 0.0
    take_up_time: float = 0.3


def shelf_compliance(geometry: Geometry, item: Item, along: float) -> float:
    """A shaft contact's series compliance [m/N]: the item's dent and the rod's bending at
    ``along`` [m] up from the tip, ``1/k_item + 1/k_rod(along)``."""
    return 1.0 / item.contact_stiffness + 1.0 / rod_bending_stiffness(geometry, along)


def check_shelf_scene(rack: Rack | None, wrist_tilt: float) -> None:
    """Refuse a shelf without a rack under a quarter-turned gripper.

    Raises:
        PlanningError: ``limit="scene"``.
    """
    if rack is None or abs(wrist_tilt - 0.5 * np.pi) > 1e-12:
        raise PlanningError(
            "a lift carries the item on the lower stick's shaft: it needs the gripper a "
            "quarter turn over the item on a rack",
            limit="scene",
        )


def shelf_centre(
    item: Item,
    rot_item: NDArray,
    r_wg: NDArray,
    line: NDArray,
    centre_off_com: NDArray,
    tcp_in_gripper: NDArray,
    *,
    shelf: Shelf,
    sock_radius: float,
) -> tuple[NDArray[np.float64], float]:
    """A shelf grasp's centre in the gripper frame [m] and its contact's distance up the rod
    from the tip [m]: the lower face ``r_rod`` off the pivot's x (the rod along z), the sock
    ``margin`` past the item's far side along the sticks, the centre moved back up the sticks
    by half that distance."""
    sticks = r_wg @ np.array([0.0, 0.0, 1.0])  # world, pivot to tip
    reach = item.support(rot_item.T @ sticks) - float(centre_off_com @ sticks)
    along = reach + sock_radius + shelf.margin
    below = item.support(rot_item.T @ -line) + float(centre_off_com @ line)
    centre = np.array([shelf.pivot_x + shelf.geometry.stick_radius + below, *tcp_in_gripper[1:]])
    centre[2] -= 0.5 * along
    return centre, float(along)


def on_shaft(contact: Contact, along: float, stick_radius: float, sock_radius: float) -> Contact:
    """``contact`` taken on the rod's cylinder ``along`` up from the tip, the rod along the
    gripper's z axis: its touching, pre-grasp and open tips moved by the same step."""
    step = (sock_radius - stick_radius) * contact.normal + along * np.array([0.0, 0.0, 1.0])
    return dataclasses.replace(
        contact,
        touch=contact.touch + step,
        pre=contact.pre + step,
        open=contact.open + step,
        along=along,
    )
