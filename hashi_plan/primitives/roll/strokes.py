"""Turns about the vertical beyond one stroke: several strokes, the item put down and grasped
again between them.

A turn about the gripper's z axis (vertical, the gripper upright) leaves an item standing on
the support, so it can be set down between strokes and grasped afresh; about y it would be
tilted, so there is no regrasp (:func:`~hashi_plan.primitives.roll.solve.plan_roll` refuses such
turns with the reachable stroke). The contact-mode sequence of each stroke but the last:
both sticks rolling the item in the air; lowered with the contacts fixed; the support taking
the weight as the squeeze is released; no contact as the sticks open and move to the next
grasp; then close, squeeze and lift again.

Each stroke is solved free, as a single stroke is. The put-down is then planned from where the
stroke left things: a grasp whose scene is the stroke's last knot lowered to the support (the
item where the stroke left it, touched where its contacts ended, the gripper where it held
it), whose lift ends on the stroke's load
(:func:`~hashi_plan.primitives.grasp.problem.build_grasp`'s ``end_load``), played backwards
(:func:`~hashi_plan.primitives.core.sequence.reverse_grasp`). A stroke that a put-down follows keeps
its last knot inside that grasp's own friction and squeeze rows
(:func:`~hashi_plan.primitives.roll.problem.build_roll`'s ``put_down``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.motion import Segment
from hashi_plan.primitives.core.recheck import recheck
from hashi_plan.primitives.core.scene import GRIPPER_DOWN, Scene, make_scene
from hashi_plan.primitives.core.sequence import concatenate, reverse_grasp, transit
from hashi_plan.primitives.core.setup import built_problems
from hashi_plan.primitives.grasp.problem import GraspOptions, scene_keywords
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.primitives.roll.problem import RollOptions, build_roll
from hashi_plan.primitives.roll.stroke import assemble_roll, solve_stroke
from hashi_plan.robot.model import Robot

#: Most the two contacts' heights may differ at a stroke's end for a put-down along the line
#: through them, which is horizontal [m].
LEVEL_TOLERANCE = 1e-7


def plan_strokes(
    robot: Robot,
    item: Item,
    angle: float,
    count: int,
    grasp: Plan,
    options: RollOptions,
    first: tuple | None = None,
) -> Plan:
    """``count`` strokes about the gripper's z axis, putting the item down and grasping it
    again along the gripper's x axis between them (see the module docstring).

    Args:
        first: the first stroke's problem, built with ``put_down=True``, already solved,
            ``(problem, values, info)`` (:func:`~hashi_plan.primitives.roll.solve.plan_roll` probes
            it), so it is not solved twice.

    Raises:
        PlanningError: a stroke, a put-down, a regrasp or a move between strokes is
            infeasible.
    """
    stroke = angle / count
    kept = built_problems(robot)
    pieces = []
    for j in range(count):
        last = j == count - 1
        if j == 0 and first is not None:
            problem, values, info = first
        else:
            put_down = options.put_down or not last
            problem = build_roll(
                robot, item, grasp, stroke, "z", options, put_down=put_down, templates=kept
            )
            values, info = solve_stroke(problem, options)
        rolled = assemble_roll(robot, grasp, problem, values, info, options)
        pieces.append(rolled)
        if last:
            if options.put_down:
                pieces.append(set_down(robot, item, options.grasp, rolled))
            break
        place = set_down(robot, item, options.grasp, rolled)
        regrasp = hand_over_scenes(robot, item, options.grasp, rolled)[1]
        following = plan_grasp(robot, item, options.grasp, scene=regrasp)
        pieces += [place, transit(robot, place, following, item)]
        grasp = following
    # the last stroke's limits, options and solver record, a put-down after it or not
    plan = concatenate(pieces, "roll", records=rolled)
    return recheck(plan, info["status"])


def set_down(robot: Robot, item: Item, options: GraspOptions, rolled: Plan) -> Plan:
    """The item set down where the stroke ``rolled`` left it, and let go: the put-down grasp
    (:func:`hand_over_scenes`), ending on the stroke's last load, played backwards."""
    put_down = hand_over_scenes(robot, item, options, rolled)[0]
    held = plan_grasp(robot, item, options, scene=put_down, end_load=end_load(rolled))
    return reverse_grasp(held)


def end_load(rolled: Plan) -> tuple[float, float]:
    """Contact 0's normal force [N] and torsion [N m] at ``rolled``'s last knot."""
    stick = rolled.sticks[0]
    squeeze = float(stick.contact_force[-1] @ stick.contact_normal[-1])
    return squeeze, float(stick.contact_torsion[-1])


def hand_over_scenes(
    robot: Robot, item: Item, options: GraspOptions, rolled: Plan
) -> tuple[Scene, Scene]:
    """The scenes of the put-down after the stroke ``rolled`` and of the grasp after it.

    Both have the item resting straight below where the stroke's last knot holds it, and the
    gripper straight below where it is then, by the same drop, so the arm moves only down and
    up between strokes:

    - the put-down's grasp line runs through the two contacts the stroke ended on (horizontal,
      at their height, its offset from the centre as it is), so its contacts are those, and
      its lift rises to the stroke's own height;
    - the next grasp's runs along the gripper's x axis through the centre at the same
      height, and lifts by ``options.lift``.

    Raises:
        PlanningError: the gripper is not upright, the item not standing, or the contacts not
            level (so no horizontal grasp line runs through them).
    """
    base_quat = rolled.base_quaternion[-1]
    r_wg = Rotation.from_quat(base_quat, scalar_first=True).as_matrix()
    r_wi = Rotation.from_quat(rolled.object_quaternion[-1], scalar_first=True).as_matrix()
    points = [s.contact_surface_point[-1] for s in rolled.sticks]
    rise = points[1][2] - points[0][2]
    if not np.allclose(r_wg, GRIPPER_DOWN, atol=1e-9) or abs(r_wi[2, 2] - 1.0) > 1e-9:
        raise PlanningError(
            "a put-down between strokes needs the gripper upright and the item standing",
            limit="regrasp",
        )
    if abs(rise) > LEVEL_TOLERANCE:
        raise PlanningError(
            f"the stroke ended with its contacts {abs(rise) * 1e3:.4f} mm apart in height (at "
            f"most {LEVEL_TOLERANCE * 1e3:g} mm): no horizontal grasp line puts it down",
            limit="regrasp",
        )
    centre = rolled.object_position[-1]
    yaw = float(np.arctan2(r_wi[1, 0], r_wi[0, 0]))
    resting_z = options.support_height + item.support(r_wi.T @ np.array([0.0, 0.0, -1.0]))
    lowered = centre[2] - resting_z  # how far the put-down lowers it
    base = rolled.base_position[-1] - np.array([0.0, 0.0, lowered])
    line_height = points[0][2] - lowered - options.support_height
    line = points[1] - points[0]
    line[2] = 0.0
    line /= np.linalg.norm(line)
    across = np.array([-line[1], line[0], 0.0])
    offset = float((points[0] - centre) @ across)
    centre_xy = (float(centre[0]), float(centre[1]))

    def scene(grasp_yaw: float, line_offset: float, lift: float) -> Scene:
        # where make_scene puts the grasp centre: on the line, line_offset across it
        across_line = np.array([-np.sin(grasp_yaw), np.cos(grasp_yaw), 0.0])
        on_line = np.array([*centre_xy, options.support_height + line_height])
        tcp = GRIPPER_DOWN.T @ (on_line + line_offset * across_line - base)
        return make_scene(
            item,
            **{**scene_keywords(robot, options), "tcp_in_gripper": tcp},
            item_yaw=yaw,
            grasp_yaw=grasp_yaw,
            line_offset=line_offset,
            line_height=line_height,
            centre_xy=centre_xy,
            dt=options.dt,
            motion_dt=options.motion_dt,
            segments=(Segment("translate", options.lift_time, displacement=(0.0, 0.0, lift)),),
        )

    put_down = scene(float(np.arctan2(line[1], line[0])), offset, lowered)
    regrasp = scene(0.0, 0.0, options.lift)
    return put_down, regrasp
