r"""The cradle: a pinch whose grasp line runs below a round item's centre.

Pinched through its centre, an item's weight rests on friction alone: the squeeze must be at
least :math:`m g\, s / (2\mu)`, and every newton of it loads the sensors in torque. Below the
centre of an item whose sides curve under it (an ellipsoid, a cylinder or capsule lying on
its side), each contact's normal into the item points up, by :math:`\varphi`, and carries
part of the weight itself. Holding the item still then needs only

.. math::

    2 f_n (\sin\varphi + (\mu/s) \cos\varphi) \ge m g,

(the two normals' vertical parts and their friction, for a symmetric pair on a circle). The
lower the line, the larger :math:`\varphi`. Three things bound it:

- the touching socks stay clear of the support (``support_clearance``; the tips close along
  the line, level, so the open ones are no lower);
- the rods clear the item's bulge above the socks
  (:func:`~hashi_plan.primitives.grasp.shafts.shaft_margin`, the grasp's shaft rows with no
  force yet);
- the normals tilt up no further than the friction cone's half angle,
  :math:`\tan\varphi \le \mu/s`: then a level squeeze lies within each cone, and no
  squeeze, however hard (a controller's), pushes the item up out of the cradle. Past it,
  :math:`2 f_n (\sin\varphi - (\mu/s)\cos\varphi) > m g` does: the small shrimp's
  cradle at its rods' limit, 22 degrees against its cone's 7, is ejected by the least
  squeeze.

:func:`cradle_height` finds the lowest line they allow by bisection on the scene (no solve),
and :func:`cradle_options` puts it in the options; the grasp's problem, rows, re-check and
MuJoCo verification are the pinch's. An item whose normals barely tilt at the lowest line
(its centre just over the lowest the socks may go) gains nothing and is refused.

Only items curved both ways (:data:`CRADLED_SHAPES`): held below its centre, an item turns
about the grasp line as soon as it rests off it along its length, and the squeeze that
resists the turn (the socks' torsion) is what the cradle saves. A lying cylinder's or
capsule's straight sides do nothing against it; an ellipsoid's turn its normals back. In
the paper's transport under the trials' draws (``hashi-plan trials``, 20 draws, seed 0,
open-loop) the sushi roll so held dropped 16 where its pinch dropped 7, the potsticker 16,
while the broccoli held 12 against the pinch's 6 and the grape 7 against 4
(``docs/strategies.md``). That is measured, not derived: no stability term in the model
says where the line may go for a given shape.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.core.scene import GRAVITY, Scene
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.grasp.problem import build_scene
from hashi_plan.primitives.grasp.shafts import shaft_margin
from hashi_plan.robot.model import Robot

#: How close the bisection brings the line to the lowest the scene allows [m].
TOLERANCE = 1e-6
#: The least upward tilt of a contact's normal a cradle must reach [rad]: less, and it is a
#: pinch.
LEAST_TILT = np.radians(1.0)
#: The shapes a cradle takes: curved along their length as well as across it.
CRADLED_SHAPES = ("ellipsoid", "sphere")


def cradle_clear(robot: Robot, item: Item, options: GraspOptions, line_height: float) -> bool:
    """Whether a grasp line ``line_height`` over the support [m] keeps the touching socks over
    the support, the rods clear of the item, and the normals within the friction cone's
    half angle of the level."""
    try:
        scene = build_scene(robot, item, dataclasses.replace(options, line_height=line_height))
    except PlanningError:  # the socks on the support, or the line missing the item
        return False
    if shaft_margin(robot, scene).margin < 0.0:
        return False
    cone = np.arctan(item.friction / options.friction_margin)
    return normal_tilt(scene) <= cone


def normal_tilt(scene: Scene) -> float:
    """The larger upward tilt of the contacts' normals into the item from the level [rad]."""
    up = -scene.base(0.0).rotation.T @ GRAVITY / np.linalg.norm(GRAVITY)  # gripper frame
    return max(float(np.arcsin(np.clip(c.normal @ up, -1.0, 1.0))) for c in scene.contacts)


def cradle_height(robot: Robot, item: Item, options: GraspOptions) -> float:
    """The lowest grasp line over the support that :func:`cradle_clear` allows [m], within
    :data:`TOLERANCE`, by bisection between the lowest line the socks allow and the centre
    of mass (the clearances only shrink as the line falls, on a convex item).

    Raises:
        PlanningError: a shape not curved along its length (``limit="scene"``); the centre
            lower than the socks may go, so that no line runs below it (``limit="support
            clearance"``); the line through it not clear itself (``limit="shaft
            clearance"``); or the normals at the lowest line tilting up less than
            :data:`LEAST_TILT` (``limit="scene"``: a cradle of it is a pinch).
    """
    if item.shape not in CRADLED_SHAPES:
        raise PlanningError(
            f"no cradle of {item.name}: a {item.shape}'s sides run straight along it, and held "
            f"below its centre it turns about the grasp line (a cradle takes {CRADLED_SHAPES})",
            limit="scene",
        )
    low = robot.geometry.sock_radius + options.support_clearance
    centre = build_scene(robot, item, dataclasses.replace(options, line_height=None))
    high = float(centre.com_world[2] - options.support_height)
    if high <= low:
        raise PlanningError(
            f"no cradle of {item.name}: its centre, {high * 1e3:.1f} mm up, is lower than the "
            f"socks may go ({low * 1e3:.1f} mm, their radius and the clearance), so no grasp "
            "line runs below it",
            limit="support clearance",
            needed=low,
            allowed=high,
        )
    if not cradle_clear(robot, item, options, high):
        raise PlanningError(
            f"a cradle of {item.name}: its rods cut it even with the line through its centre",
            limit="shaft clearance",
        )
    while high - low > TOLERANCE:
        middle = 0.5 * (low + high)
        low, high = (low, middle) if cradle_clear(robot, item, options, middle) else (middle, high)
    scene = build_scene(robot, item, dataclasses.replace(options, line_height=high))
    tilt = normal_tilt(scene)
    if tilt < LEAST_TILT:
        raise PlanningError(
            f"a cradle of {item.name} gains nothing: at the lowest line the support and its "
            f"rods allow, {high * 1e3:.2f} mm up, its contacts' normals tilt up only "
            f"{np.degrees(tilt):.2f} deg (a cradle needs {np.degrees(LEAST_TILT):g})",
            limit="scene",
        )
    return high


def cradle_options(robot: Robot, item: Item, options: GraspOptions) -> GraspOptions:
    """``options`` with the cradle's grasp line if their strategy is the cradle: the
    caller's ``line_height`` if it gives one, else :func:`cradle_height`; other strategies'
    options as they are.

    Raises:
        PlanningError: as :func:`cradle_height`.
    """
    if options.strategy != "cradle" or options.line_height is not None:
        return options
    return dataclasses.replace(options, line_height=cradle_height(robot, item, options))
