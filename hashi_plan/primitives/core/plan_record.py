"""The plan file's records of the robot and the item, the same for every primitive: enough to
redo the closed-form kinematics, the tick conversion and the physics from the file alone."""

from __future__ import annotations

from hashi_plan.items import Item
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.primitives.core.stick_model import rod_mass
from hashi_plan.robot.geometry import SHAFT_HEIGHTS, tip_bending_stiffness
from hashi_plan.robot.limits import (
    SENSOR_FORCE_LIMIT,
    SENSOR_TORQUE_LIMIT,
    ServoMargins,
    sensor_limits,
    usable_limits,
)
from hashi_plan.robot.model import Robot


def plan_geometry(robot: Robot) -> dict:
    """The ``geometry`` block of a plan file."""
    g = robot.geometry
    m_rod, rod_centre = rod_mass(robot)
    return {
        "profile": g.profile,
        "l_c": g.stick_length,
        "l_j": g.linkage_length,
        "l_p": g.pitch_horn_length,
        "l_y": g.yaw_horn_length,
        "servo_offset": g.servo_offset,
        "sock_radius": g.sock_radius,
        "stick_radius": g.stick_radius,
        "tip_stiffness": tip_bending_stiffness(g),
        "ft_sensor_offset": g.ft_sensor_offset,
        "rod_mass": m_rod,
        "rod_centre": rod_centre,
        "sticks": [_stick_geometry(robot, k) for k in (0, 1)],
        "calibration": calibration_record(robot),
    }


def calibration_record(robot: Robot) -> dict | None:
    """Which calibration overlay the robot carries (``None``: the profile as it is): the
    data it was fitted on and when, so that a plan is not run on another."""
    cal = robot.calibration
    if cal is None:
        return None
    return {
        str(stick): {
            "data_sha256": stick_cal.provenance.get("data_sha256", ""),
            "date": stick_cal.provenance.get("date", ""),
        }
        for stick, stick_cal in sorted(cal.sticks.items())
    }


def _stick_geometry(robot: Robot, stick: int) -> dict:
    """Per-stick geometry of a plan file: enough to redo the closed-form kinematics and the
    tick conversion from the file alone."""
    kin = robot.sticks[stick]
    horns = {}
    for horn in (kin.pitch, kin.yaw):
        horns[horn.name] = {
            "axis_point": list(horn.axis_point),
            "axis": list(horn.axis),
            "zero_dir": list(horn.zero_dir),
            "length": horn.length,
            "lever": horn.lever,
            "linkage": horn.linkage,
            "branch": horn.branch,
            "limits": list(horn.limits),
        }
    servos = {}
    for role in ("linear", "pitch", "yaw"):
        servo = robot.servos.servo(stick, role)
        servos[role] = {
            "id": servo.id,
            "sign": servo.sign,
            "zero": servo.zero,
            "tick_min": servo.tick_min,
            "tick_max": servo.tick_max,
            "ticks_per_unit": servo.ticks_per_unit,
        }
    return {
        "pivot_in_gripper": robot.pivot_in_gripper(stick).tolist(),
        "axes": {"pitch": list(kin.pitch.axis), "yaw": list(kin.yaw.axis)},
        "horns": horns,
        "branch": kin.branch,
        "travel_limits": list(kin.travel_limits),
        "servos": servos,
    }


def item_record(item: Item) -> dict:
    """The plan file's ``item`` record of ``item`` (SI units)."""
    return {
        "name": item.name,
        "shape": item.shape,
        "axis": item.axis,
        "dimensions": list(item.dimensions),
        "mass": item.mass,
        "inertia": list(item.inertia),
        "friction": item.friction,
        "support_friction": item.support_friction,
        "torsional_friction": item.torsional_friction,
        "contact_stiffness": item.contact_stiffness,
        "damage_force": item.damage_force,
    }


def hardware_limits(robot: Robot, margins: ServoMargins, sensor_limit: str) -> dict:
    """The part of a plan's ``limits`` block every primitive shares: the sensor bounds kept
    and the measuring ranges beyond which readings saturate (``sensor_*_range``), the joint
    ranges, the servo and leadscrew limits enforced, the roll's and the flip's shaft points
    above the tip centre on the rod's axis [m], and gravity."""
    force, torque = sensor_limits(robot, sensor_limit)
    return {
        "sensor_force": force,
        "sensor_torque": torque,
        "sensor_force_range": SENSOR_FORCE_LIMIT,
        "sensor_torque_range": SENSOR_TORQUE_LIMIT,
        "travel": [list(robot.sticks[k].travel_limits) for k in (0, 1)],
        "pitch": [list(robot.sticks[k].pitch.limits) for k in (0, 1)],
        "yaw": [list(robot.sticks[k].yaw.limits) for k in (0, 1)],
        **usable_limits(robot, margins),
        "shaft_heights": [h * robot.geometry.sock_radius for h in SHAFT_HEIGHTS],
        "gravity": GRAVITY.tolist(),
    }
