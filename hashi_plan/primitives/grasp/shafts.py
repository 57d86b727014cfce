"""Where the rods pass the item at the touch: the grasp's shaft rows with no force yet.

The grasp's rows (:func:`~hashi_plan.primitives.grasp.knot.shaft_rows`) keep each rod, at
points ``d`` up its axis ``u`` (pivot to tip) from the tip, beyond the item's extent along
the grasp line by the rod's radius, the item dented and the rod bent back by the squeeze.
At the touch, with no force yet, neither helps:

.. math::

    m = \\min_{i,\\,d}\\; \\sigma_i\\, (p_{tip,i} - d\\,u_i - c)\\cdot l - (w_i + r_r),

with :math:`\\sigma_0 = -1, \\sigma_1 = 1` the sides, :math:`l` the line from stick 0's
contact to stick 1's, :math:`c` the centre of mass and :math:`w_i` the item's extent toward
stick :math:`i`. The feasibility query refuses a grasp with :math:`m < 0`; the cradle lowers
its line as far as :math:`m \\ge 0` allows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hashi_plan.primitives.core.scene import Scene
from hashi_plan.primitives.grasp.parameters import (
    extent_along_line,
    grasp_line,
    grasp_shaft_heights,
)
from hashi_plan.robot.model import Robot


@dataclass(frozen=True)
class ShaftMargin:
    """The rods' least clearance of the item at the touch.

    Attributes:
        margin: the least clearance [m] (negative: a rod would cut the item by that much).
        stick: the stick it is least at.
        height: how far up its rod from the tip [m].
    """

    margin: float
    stick: int
    height: float


def shaft_margin(robot: Robot, scene: Scene) -> ShaftMargin:
    """The rods' least clearance of the item when the tips touch it (a shelf's rod, along the
    item's face by design, is not counted; with both on shelves the margin is infinite)."""
    line = grasp_line(scene)
    half_width = extent_along_line(scene, line)
    radius = robot.geometry.stick_radius
    least = ShaftMargin(np.inf, 0, 0.0)
    for stick, contact in enumerate(scene.contacts):
        if contact.along > 0.0:
            continue
        joints = robot.sticks[stick].ik(robot.tip_in_mount(stick, contact.touch))
        pivot = robot.tip_in_gripper(stick, [0.0, 0.0, joints[0]])
        axis = (contact.touch - pivot) / np.linalg.norm(contact.touch - pivot)
        side = -1.0 if stick == 0 else 1.0
        for height in grasp_shaft_heights(robot, scene):
            reach = side * float(line @ (contact.touch - height * axis - scene.com_in_gripper))
            margin = reach - (half_width[stick] + radius)
            if margin < least.margin:
                least = ShaftMargin(margin, stick, float(height))
    return least
