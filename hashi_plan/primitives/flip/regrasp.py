r"""A flip in two quarter turns, regrasped while the item stands on its side.

An item thinner than two socks' clearance cannot be pinched on one line on both of its faces:
a line low enough to pinch it lying one way up ends, once it is upside down, with the socks on
the support (:func:`~hashi_plan.primitives.flip.setup.check_geometry` refuses it). But it can be
turned a quarter turn about one line, until it stands on its side, let go there, and turned
the rest of the way about another.

Contact modes, in order: approach, close, squeeze (item lying); the first quarter turn on the
support about line :math:`L_1` (socks sticking and spinning, the support pivoting on an edge);
release, the socks backed off, standing on its side; the arm carries the gripper to the second
line while the socks touch nothing; approach, close, squeeze (standing); the second quarter
turn about :math:`L_2`; then release and back off (place), or unload the support and lift
(hold).

Where the lines are (item-fixed, across the turn's axis):

- :math:`L_1` lies at the centre's height or, if the socks would not clear the support there,
  halfway between the lowest line they clear it from and the item's top (for a 5 mm slice
  that band is half a millimetre tall: its middle leaves the most room for error), and set off
  toward the end that rises by as much as the item allows (its half-length across the line
  less a sock radius), so that the line lifts the item almost by its far end and the
  support's friction carries little.
- :math:`L_2` is :math:`L_1`'s mirror in time: the second quarter turn played backwards is a
  first quarter turn of the item lying upside down, so :math:`L_2` is placed by the same rule
  in the final pose. For a slab both lines end near its top edge as it stands, on either side
  of its mid-plane, and the regrasp moves the gripper only across its thickness.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.primitives.core.sequence import free_motion
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.flip.stroke import flip_stroke
from hashi_plan.primitives.flip.tumble import X, depth, tumble_path
from hashi_plan.robot.model import Robot

QUARTER = 0.5 * np.pi


@dataclass(frozen=True)
class Stroke:
    """One quarter turn of a regrasp flip: its options, and where the item rests and is
    pinched (the keywords of :func:`~hashi_plan.primitives.flip.setup.flip_setup`)."""

    options: FlipOptions
    pose: dict


def regrasp_strokes(robot: Robot, item: Item, options: FlipOptions) -> tuple[Stroke, Stroke]:
    """Lay out the two strokes (see the module docstring), before any solve.

    Raises:
        PlanningError: the turn is a quarter turn or less (one line does it), the item is too
            narrow or too thin for the lines, or (``end="hold"``) it could not be held up by
            its second line (:func:`check_hold`).
    """
    if abs(options.angle) <= QUARTER + 1e-9:
        raise PlanningError(
            f"a regrasp splits a flip at the quarter turn; {abs(options.angle):.3f} rad is no "
            "more than one, so one line does it (strategy 'line')",
            limit="flip strategy",
        )
    sign = float(np.sign(options.angle))
    grasp = options.grasp
    yaw = regrasp_yaw(item) if grasp.item_yaw is None else grasp.item_yaw
    grasp = replace(grasp, item_yaw=yaw)
    r_wi0 = Rotation.from_euler("z", yaw).as_matrix()
    offset = options.line_offset
    if offset is None:
        offset = regrasp_offset(robot, item, r_wi0)
    if options.end == "hold":
        check_hold(item, offset, options)
    common = {"strategy": "line", "grasp": grasp, "min_normal_force": options.regrasp_normal_force}
    first = replace(
        options,
        **common,
        end="place",
        angle=sign * QUARTER,
        duration=options.duration * QUARTER / abs(options.angle),
        line_offset=offset,
    )
    centre0 = np.array([0.0, 0.0, grasp.support_height + depth(item, r_wi0, 0.0)])
    path = tumble_path(
        item,
        r_wi0,
        centre0,
        grasp.support_height,
        angle=first.angle,
        duration=first.duration,
        dt=first.dt,
    )
    across, height = second_line(robot, item, r_wi0, options.angle, offset, grasp)
    second = replace(
        options,
        **common,
        angle=options.angle - first.angle,
        duration=options.duration - first.duration,
        line_offset=sign * across,  # flip_setup sets the line off by sign(angle) * offset
    )
    return (
        Stroke(first, {"line_height": line_height(robot, item, r_wi0, grasp)}),
        Stroke(
            second,
            {
                "tilt": first.angle,
                "line_height": height - grasp.support_height,
                "centre_xy": (float(path.centre[-1][0]), float(path.centre[-1][1])),
            },
        ),
    )


def regrasp_flip(robot: Robot, item: Item, options: FlipOptions) -> tuple[list[Plan], list[dict]]:
    """Plan the flip as two strokes about two lines (:func:`regrasp_strokes`), joined by a
    free move of the sticks while the arm carries the gripper from one line to the other.

    Returns:
        The plans in order (first stroke, the move between the lines, second stroke) and the
        two strokes' solver reports.

    Raises:
        PlanningError: as :func:`regrasp_strokes`, or a stroke or the move between them is
            infeasible (the stroke's reason, prefixed by which).
    """
    pieces, infos = [], []
    strokes = regrasp_strokes(robot, item, options)
    for which, stroke in zip(("first", "second"), strokes, strict=True):
        try:
            _, plans, info = flip_stroke(robot, item, stroke.options, **stroke.pose)
        except PlanningError as err:
            raise err.reworded(f"the {which} quarter turn fails: {err}") from err
        if pieces:
            before, after = pieces[-1], plans[0]
            pieces.append(
                free_motion(
                    robot,
                    np.stack([s.joints[-1] for s in before.sticks]),
                    np.stack([s.joints[0] for s in after.sticks]),
                    before,
                    -1,
                    item,
                    phase="transit",
                    base_goal=after.base_position[0],
                )
            )
        pieces += plans
        infos.append(info)
    return pieces, infos


def regrasp_yaw(item: Item) -> float:
    """The item's yaw for a regrasp [rad]: its longer horizontal side along the grasp line, so
    that between the strokes it stands on a long edge, as low and as steady as it can."""
    return 0.0 if item.dimensions[0] >= item.dimensions[1] else 0.5 * np.pi


def check_hold(item: Item, offset: float, options: FlipOptions) -> None:
    r"""Refuse to hold the item up by the second line: it is set off from the centre by
    ``offset``, so lifted, the item hangs on it with a moment :math:`m g\,o` that only the
    socks' static torsion :math:`2(\mu_t/s)f_n` holds, which needs
    :math:`f_n \ge m g\,o\,s/(2\mu_t)`.

    Raises:
        PlanningError: that squeeze exceeds the item's damage force.
    """
    torsion = item.torsional_friction / options.grasp.friction_margin
    needed = item.mass * float(np.linalg.norm(GRAVITY)) * offset / (2.0 * torsion)
    if needed > item.damage_force:
        raise PlanningError(
            f"holding the flipped {item.name} up by its second grasp line, {offset * 1e3:.1f} mm "
            f"off its centre, needs a squeeze of {needed:.2g} N for the socks' torsion to carry "
            f"its weight; the damage limit allows {item.damage_force:.2g} N (end='place' leaves "
            "it on the support, to be grasped again at its centre)",
            limit="damage force",
            needed=needed,
            allowed=item.damage_force,
        )


def regrasp_offset(robot: Robot, item: Item, r_wi0: np.ndarray) -> float:
    """The lines' offset toward the end that rises [m]: the item's half-length across the
    line, less a sock radius."""
    half = item.support(r_wi0.T @ np.array([0.0, 1.0, 0.0]))
    offset = half - robot.geometry.sock_radius
    if offset <= 0.0:
        raise PlanningError(
            f"the {item.name} is {2 * half * 1e3:.1f} mm across its grasp line, no more than a "
            "sock's diameter: there is no room to set the line off toward the end that rises",
            limit="flip geometry",
        )
    return float(offset)


def line_height(robot: Robot, item: Item, r_wi: np.ndarray, grasp) -> float:
    """Height of a line pinching ``item`` resting as ``r_wi`` above the support [m]: its
    centre's, or if the socks would not clear the support there, halfway between the lowest
    line they clear it from and the item's top.

    Raises:
        PlanningError: the item's top is lower than that lowest line.
    """
    centre = depth(item, r_wi, 0.0)
    lowest = robot.geometry.sock_radius + grasp.support_clearance
    if centre >= lowest:
        return float(centre)
    top = centre + item.support(r_wi.T @ np.array([0.0, 0.0, 1.0]))
    if top < lowest:
        raise PlanningError(
            f"the {item.name} is {top * 1e3:.1f} mm tall as it lies; pinching it takes "
            f"{lowest * 1e3:.1f} mm (sock radius and clearance)",
            limit="support clearance",
            needed=lowest,
            allowed=top,
        )
    return float(0.5 * (lowest + top))


def second_line(
    robot: Robot, item: Item, r_wi0: np.ndarray, angle: float, offset: float, grasp
) -> tuple[float, float]:
    """Where the second line is at the quarter turn, world: its offset from the centre across
    the line and its height [m] (the support at ``grasp.support_height``, the centre at world
    x = y = 0; the caller shifts it).

    It is the first line's rule applied to the final pose with the turn reversed: at
    :func:`line_height` there, set off by ``offset`` toward the end that rises when the turn
    is played backwards (the far one).
    """
    quarter = np.sign(angle) * QUARTER
    r_end = Rotation.from_rotvec(angle * X).as_matrix() @ r_wi0
    r_mid = Rotation.from_rotvec(quarter * X).as_matrix() @ r_wi0
    centre_end = depth(item, r_wi0, angle)
    line_end = np.array(
        [0.0, -np.sign(angle) * offset, line_height(robot, item, r_end, grasp) - centre_end]
    )
    line_mid = r_mid @ (r_end.T @ line_end)
    centre_mid = grasp.support_height + depth(item, r_wi0, quarter)
    return float(line_mid[1]), float(centre_mid + line_mid[2])
