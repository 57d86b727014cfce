"""The hardware limits every planner enforces: the F/T sensors' ranges, the servos' and the
leadscrews' ratings times a usable margin, and the joint ranges, each kept a hair inside so
that a solver's tolerance never lands a plan beyond them.

These are properties of the robot, not of a primitive: the grasp, the roll and the flip all
read them here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from hashi_plan.errors import InputError

if TYPE_CHECKING:
    from hashi_plan.kinematics import StickKinematics
    from hashi_plan.robot.geometry import Geometry
    from hashi_plan.robot.model import Robot

#: The F/T sensors' measuring ranges per axis (paper: "an allowable force limit of +-25 N and
#: torque limit of +-125 mNm"; a Resense HEX12, the authors' setup guide): readings beyond them
#: are not to be trusted, so a plan whose readings feed back stays within them.
SENSOR_FORCE_LIMIT = 25.0  # [N]
SENSOR_TORQUE_LIMIT = 0.125  # [N m]
#: The lateral tip force the paper's hardness test put on the sticks without harm [N]:
#: squeezed between them, the three soft silicone blocks read lateral forces about 2.25 N
#: apart, so the firmest of them at least 4.5 N. On the authors' sticks (as built:
#: :data:`PROOF_STICK_LENGTH` below the pivot) that is a moment of 4.5 N x (168 mm + the
#: sensor's offset above the pivot) about each sensor, about 0.9 N m: seven times the
#: measuring range (:func:`sensor_torque_proof`). The overload rating itself is not published;
#: this is a load the hardware is known to have survived, not a rating.
PROOF_TIP_FORCE = 2 * 2.25  # [N]
PROOF_STICK_LENGTH = 0.168  # [m] the authors' control script's l_c (the gripper they tested)
#: The share of the proven sensor torque a plan that need not read its sensors may use: half,
#: a margin for what the test did not show (repeated loads, other axes loaded at once).
PROOF_USE = 0.5
#: How a plan treats the sensor torque (``GraspOptions.sensor_limit``): ``"range"`` keeps every
#: reading within the measuring range (a plan that feeds the readings back needs them);
#: ``"proof"`` lets the torque exceed the range, the readings then saturating, up to
#: :data:`PROOF_USE` of the proven load, :func:`sensor_torque_proof` (an open-loop plan needs no
#: readings).
SENSOR_LIMITS = ("range", "proof")
#: How far inside a sensor limit the planner keeps, relative to the larger of 1 and the limit:
#: IPOPT relaxes every bound by 1e-8 of that (``bound_relax_factor``), and the plan's re-check
#: (:func:`hashi_plan.plan.check.check_plan`) allows 1e-9 beyond a sensor limit. The medium
#: shrimp's 90 degree roll ended 2.6e-9 N m over the torque limit without it, and was refused.
LIMIT_MARGIN = 2e-8


def sensor_torque_proof(geometry: Geometry) -> float:
    """The sensor torque [N m] the paper's hardness test is known to have put on a sensor
    (:data:`PROOF_TIP_FORCE` at the end of the authors' stick), with the profile's sensor
    offset."""
    return PROOF_TIP_FORCE * (PROOF_STICK_LENGTH + geometry.ft_sensor_offset)


def sensor_limits(robot: Robot, kind: str) -> tuple[float, float]:
    """The sensor force [N] and torque [N m] per axis a plan of ``kind`` (one of
    :data:`SENSOR_LIMITS`) keeps within.

    Raises:
        InputError: an unknown kind.
    """
    if kind == "range":
        return SENSOR_FORCE_LIMIT, SENSOR_TORQUE_LIMIT
    if kind == "proof":
        return SENSOR_FORCE_LIMIT, PROOF_USE * sensor_torque_proof(robot.geometry)
    raise InputError(f"sensor_limit {kind!r}: valid choices are {SENSOR_LIMITS}")


def sensor_bounds(robot: Robot, kind: str) -> tuple[float, float]:
    """:func:`sensor_limits` as every planner (grasp, roll, flip) enforces them,
    :data:`LIMIT_MARGIN` inside."""
    force, torque = sensor_limits(robot, kind)
    return force - LIMIT_MARGIN * max(1.0, force), torque - LIMIT_MARGIN * max(1.0, torque)


#: How far inside each servo and travel range the planner keeps [rad, m]: IPOPT relaxes
#: constraint bounds by 1e-8 (``bound_relax_factor``), and the kinematics refuse joints a hair
#: beyond a range.
RANGE_MARGIN = 1e-7


class ServoMargins(Protocol):
    """The usable fractions of the servo and leadscrew ratings a plan may use
    (:class:`~hashi_plan.primitives.grasp.options.GraspOptions` has them)."""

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
