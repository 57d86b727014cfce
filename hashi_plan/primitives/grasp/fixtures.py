"""A grasp's numbers of the fixture the item sits in or on: a container's walls and rim, a
rack's slot and floor, as the knot rows' parameters
(:data:`~hashi_plan.primitives.grasp.knot.PARAMETERS`); without one, values that leave room
to spare, the rows being absent.
"""

from __future__ import annotations

import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.primitives.core.scene import Scene


def container_parameters(scene: Scene, stick_length: float) -> dict:
    """The container's values of :data:`~hashi_plan.primitives.grasp.knot.PARAMETERS` (room
    to spare, and unused, without one).

    Raises:
        PlanningError: the arm moves sideways while the rows hold (they take the container's
            centre from the gripper's origin as one number).
    """
    box = scene.container
    if box is None:
        return {
            "rim": scene.support_height,
            "container_margin": 0.0,
            "stick_length": stick_length,
            "container_centre": (0.0, 0.0),
            "container_room": (1.0, 1.0),
        }
    held = [
        b.position[:2]
        for b, p in zip(scene.knot_bases, scene.phases, strict=True)
        if p != "transport"
    ]
    if np.ptp(np.array(held), axis=0).max() > 1e-9:
        raise PlanningError("a grasp in a container lifts straight up before any transport")
    return {
        "rim": box.rim(scene.support_height),
        "container_margin": box.margin,
        "stick_length": stick_length,
        "container_centre": np.asarray(box.centre) - held[0],
        "container_room": box.half - box.margin,
    }


def floor_height(scene: Scene) -> float:
    """The lowest a stick may reach: the support, or a rack's floor beneath it [m]."""
    return scene.support_height if scene.rack is None else scene.rack.floor(scene.support_height)


def rack_parameters(scene: Scene) -> dict:
    """The rack's values of :data:`~hashi_plan.primitives.grasp.knot.PARAMETERS` (room to
    spare, and unused, without one): its slot's centre across it from the gripper's origin
    (the arm does not move across it until the transport, when the rows end), the slot's half
    width less the margin, and its floor over which the sticks keep the margin [m]."""
    rack = scene.rack
    if rack is None:
        return {"rack_centre": 0.0, "rack_band": 1.0, "rack_floor": scene.support_height - 1.0}
    across = {
        round(float(b.position[1]), 12)
        for b, phase in zip(scene.knot_bases, scene.phases, strict=True)
        if phase != "transport"
    }
    if len(across) != 1:
        raise PlanningError("a grasp on a rack moves the arm along its slot and up, not across")
    return {
        "rack_centre": rack.centre[1] - across.pop(),
        "rack_band": 0.5 * rack.slot - rack.margin,
        "rack_floor": rack.floor(scene.support_height) + rack.margin,
    }
