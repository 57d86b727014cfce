"""Cross-checking a plan's servo goals with a second IK: mink on the loop-closed MuJoCo model.

The plan's joints come from the closed-form IK; :func:`cross_check_ik` asks mink, which
shares no code with it, for the joints that put each tip where the plan says, and compares
the two as the servos would see them, in ticks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.ik.mink_ik import solve_mink_ik
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot


@dataclass(frozen=True)
class IKCrossCheck:
    """How far mink's joints for a plan's tips lie from the plan's own.

    Attributes:
        ticks: per servo (stick 0's linear, pitch, yaw, then stick 1's), the largest
            difference over the knots [ticks].
        knot: the knot of the largest difference.
        tip_residual: mink's largest tip error [m]; loop_residual: its largest loop gap [m].
    """

    ticks: tuple[int, ...]
    knot: int
    tip_residual: float
    loop_residual: float

    @property
    def worst(self) -> int:
        """The largest difference of any servo [ticks]."""
        return max(self.ticks)


def cross_check_ik(robot: Robot, plan: Plan) -> IKCrossCheck:
    """Solve every knot's tips (world frame in the plan) with mink in the gripper frame, from
    home, and compare the goal ticks with the plan's."""
    rotations = Rotation.from_quat(plan.base_quaternion, scalar_first=True)
    tips = np.stack(
        [rotations.inv().apply(s.tip - plan.base_position) for s in plan.sticks], axis=1
    )
    result = solve_mink_ik(robot, tips)
    ticks = np.concatenate([robot.joints_to_ticks(k, result.joints[:, k]) for k in (0, 1)], axis=1)
    planned = np.concatenate([plan.sticks[k].ticks for k in (0, 1)], axis=1)
    difference = np.abs(ticks - planned)
    return IKCrossCheck(
        ticks=tuple(int(v) for v in difference.max(axis=0)),
        knot=int(np.argmax(difference.max(axis=1))),
        tip_residual=float(result.tip_residual.max()),
        loop_residual=float(result.loop_residual.max()),
    )
