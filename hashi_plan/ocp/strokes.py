"""Turns about the vertical beyond one stroke: several strokes, the item put down and grasped
again between them.

A turn about the gripper's z axis (vertical, the gripper upright) leaves an item standing on
the support, so it can be set down between strokes and grasped afresh; about y it would be
tilted, so there is no regrasp (:func:`~hashi_plan.ocp.roll_solve.plan_roll` refuses such
turns with the reachable stroke). The contact-mode sequence of each stroke but the last:
both sticks rolling the item in the air; lowered with the contacts fixed; the support taking
the weight as the squeeze is released; no contact as the sticks open and move to the next
grasp; then close, squeeze and lift again.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.items import Item
from hashi_plan.ocp.roll import RollOptions, build_roll, held_state
from hashi_plan.ocp.roll_solve import _check, _solve, assemble_roll
from hashi_plan.ocp.sequence import concatenate, reverse_grasp, transit
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot


def plan_strokes(
    robot: Robot,
    item: Item,
    angle: float,
    count: int,
    grasp: Plan,
    options: RollOptions,
    first: tuple | None = None,
) -> Plan:
    """Several strokes about the gripper's z axis, putting the item down and grasping it again
    between them (the item stands on the support, so a turn about the vertical leaves it
    standing).

    Each stroke but the last ends exactly on the lift-end state of a grasp of the turned item
    along the line its contacts ended on; the put-down is that grasp reversed, then the sticks
    move freely to the next grasp's start, which grasps along the gripper's x axis again.

    Args:
        first: the first stroke's free problem already solved, ``(problem, values, info)``
            (:func:`~hashi_plan.ocp.roll_solve.plan_roll` probes it), so it is not solved twice.

    Raises:
        PlanningError: a stroke, a regrasp or a move between strokes is infeasible.
    """
    from hashi_plan.ocp.solve import plan_grasp

    stroke = angle / count
    pieces = []
    for j in range(count):
        if j == 0 and first is not None:
            free, values, info = first
        else:
            free = build_roll(robot, item, grasp, stroke, "z", options)
            values, info = _solve(free, options)
        if j == count - 1:
            pieces.append(assemble_roll(robot, grasp, free, values, info))
            break
        end_plan = assemble_roll(robot, grasp, free, values, info)
        r_w = Rotation.from_quat(end_plan.object_quaternion[-1], scalar_first=True).as_matrix()
        yaw = float(np.arctan2(r_w[1, 0], r_w[0, 0]))
        line = (
            end_plan.sticks[1].contact_surface_point[-1]
            - end_plan.sticks[0].contact_surface_point[-1]
        )
        line_yaw = float(np.arctan2(line[1], line[0]))
        regrasp = plan_grasp(robot, item, replace(options.grasp, item_yaw=yaw, grasp_yaw=line_yaw))
        last = held_state(robot, regrasp)
        r_wg, base = free.start["r_wg"], free.start["base"]
        end = {
            "surface": [r_wg.T @ (s.contact_surface_point[-1] - base) for s in regrasp.sticks],
            "force": last["force"],
            "torsion": [float(s.contact_torsion[-1]) for s in regrasp.sticks],
        }
        problem = build_roll(robot, item, grasp, stroke, "z", options, end=end)
        values, info = _solve(problem, options)
        rolled = assemble_roll(robot, grasp, problem, values, info)
        place = reverse_grasp(regrasp)
        following = plan_grasp(robot, item, replace(options.grasp, item_yaw=yaw, grasp_yaw=0.0))
        pieces += [rolled, place, transit(robot, place, following, item)]
        grasp = following
    plan = concatenate(pieces, "roll")
    _check(plan, info)
    return plan
