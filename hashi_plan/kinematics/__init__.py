"""Exact closed-loop kinematics of the HASHI sticks."""

from hashi_plan.kinematics.build import joint_limits, stick_kinematics
from hashi_plan.kinematics.horn import Horn
from hashi_plan.kinematics.stick import JOINT_NAMES, LIMIT_TOL, POINT_NAMES, StickKinematics

__all__ = [
    "JOINT_NAMES",
    "LIMIT_TOL",
    "POINT_NAMES",
    "Horn",
    "StickKinematics",
    "joint_limits",
    "stick_kinematics",
]
