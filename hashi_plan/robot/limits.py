"""The hardware limits every planner enforces: the F/T sensors' ranges, the servos' and the
leadscrews' ratings times a usable margin, and the joint ranges, each kept a hair inside so
that a solver's tolerance never lands a plan beyond them.

These are properties of the robot, not of a primitive: the grasp, the roll and the flip all
read them here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from hashi_plan.kinematics import StickKinematics
    from hashi_plan.robot.model import Robot

SENSOR_FORCE_LIMIT = 25.0  # [N] per axis (paper)
SENSOR_TORQUE_LIMIT = 0.125  # [N m] per axis (paper)
#: How far inside a sensor limit the planner keeps, relative to the larger of 1 and the limit:
#: IPOPT relaxes every bound by 1e-8 of that (``bound_relax_factor``), and the plan's re-check
#: (:func:`hashi_plan.plan.check.check_plan`) allows 1e-9 beyond a sensor limit. The medium
#: shrimp's 90 degree roll ended 2.6e-9 N m over the torque limit without it, and was refused.
LIMIT_MARGIN = 2e-8
#: The sensor bounds every planner (grasp, roll, flip) enforces: :data:`LIMIT_MARGIN` inside.
SENSOR_FORCE_BOUND = SENSOR_FORCE_LIMIT - LIMIT_MARGIN * max(1.0, SENSOR_FORCE_LIMIT)
SENSOR_TORQUE_BOUND = SENSOR_TORQUE_LIMIT - LIMIT_MARGIN * max(1.0, SENSOR_TORQUE_LIMIT)

#: How far inside each servo and travel range the planner keeps [rad, m]: IPOPT relaxes
#: constraint bounds by 1e-8 (``bound_relax_factor``), and the kinematics refuse joints a hair
#: beyond a range.
RANGE_MARGIN = 1e-7


class ServoMargins(Protocol):
    """The usable fractions of the servo and leadscrew ratings a plan may use
    (:class:`~hashi_plan.primitives.grasp.problem.GraspOptions` has them)."""

    servo_speed_margin: float
    servo_torque_margin: float
    platform_margin: float


def usable_limits(robot: Robot, margins: ServoMargins) -> dict[str, float]:
    """The servo and leadscrew limits the planner enforces: the ratings times the margins
    (horn speed [rad/s] and torque [N m], platform speed [m/s] and force [N])."""
    g = robot.geometry
    return {
        "horn_speed": margins.servo_speed_margin * g.horn_servo_speed,
        "horn_torque": margins.servo_torque_margin * g.horn_servo_torque,
        "platform_speed": margins.platform_margin * g.platform_speed,
        "platform_force": margins.platform_margin * g.platform_force,
    }


def joint_ranges(kin: StickKinematics) -> dict[str, tuple[float, float]]:
    """A stick's platform travel [m] and pitch and yaw servo ranges [rad] as the planner
    enforces them, :data:`RANGE_MARGIN` inside the hardware's."""

    def inside(lo: float, hi: float) -> tuple[float, float]:
        return (lo + RANGE_MARGIN, hi - RANGE_MARGIN)

    return {
        "travel": inside(*kin.travel_limits),
        "pitch": inside(*kin.pitch.limits),
        "yaw": inside(*kin.yaw.limits),
    }
