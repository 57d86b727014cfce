"""The hardware rows of one stick at one knot, the same in every primitive: its joints within
their ranges, each horn loop able to close, and its loads (the F/T sensor's force and torque,
the servo horns' torque, the leadscrew's force) within their limits.

Each primitive computes the stick's model at the knot
(:func:`~hashi_plan.primitives.core.stick_model.stick_function`) and hands its outputs here;
the bounds are numbers or, in a problem built once and solved many times, parameters.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from hashi_plan.primitives.core.rows import Rows
from hashi_plan.robot.geometry import tip_bending_stiffness
from hashi_plan.robot.limits import joint_ranges
from hashi_plan.robot.model import Robot

#: Least circle-intersection margin of each horn loop [m^2] (``servo_angles``' margins: where
#: one is negative the linkage cannot reach the horn circle and the loop cannot close).
LINKAGE_MARGIN = 1e-8


def pose_rows(rows: Rows, ranges: Mapping, travel, theta, margins) -> None:
    """Platform travel [m] and the pitch and yaw servo angles [rad] within ``ranges``
    (:func:`~hashi_plan.robot.limits.joint_ranges`), the horn loops' margins at least
    :data:`LINKAGE_MARGIN`."""
    rows.within(ranges["travel"][0], travel, ranges["travel"][1])
    rows.within(ranges["pitch"][0], theta[0], ranges["pitch"][1])
    rows.within(ranges["yaw"][0], theta[1], ranges["yaw"][1])
    rows.at_least(margins, LINKAGE_MARGIN)


@dataclass(frozen=True)
class LoadLimits:
    """The limits of a stick's loads, each per component: the sensor force [N] and torque
    [N m], the servo horns' torque [N m] and the leadscrew's force [N]; numbers, or a built
    problem's parameters."""

    sensor_force: object
    sensor_torque: object
    horn_torque: object
    platform_force: object


def load_rows(
    rows: Rows,
    limits: LoadLimits,
    *,
    wrench,
    servo_torque,
    platform_force,
    relax: Mapping | None = None,
) -> None:
    r"""The stick's loads within ``limits``, per component: :math:`|w_{1:3}| \le` the sensor
    force limit, :math:`|w_{4:6}| \le` its torque limit, each servo's torque within the horn
    torque, the leadscrew's force within its limit.

    Args:
        relax: an elastic problem's slack per limit family (``"sensor force"``,
            ``"sensor torque"``, ``"servo torque"``): a family in it holds
            :math:`|v| \le b + s` instead, as two one-sided rows.
    """
    relax = relax or {}
    for value, bound, family in (
        (wrench[:3], limits.sensor_force, "sensor force"),
        (wrench[3:], limits.sensor_torque, "sensor torque"),
        (servo_torque, limits.horn_torque, "servo torque"),
    ):
        if family in relax:
            rows.at_most(value - relax[family], bound)
            rows.at_least(value + relax[family], -bound)
        else:
            rows.within(-bound, value, bound)
    rows.within(-limits.platform_force, platform_force, limits.platform_force)


def contact_stick_rows(
    rows: Rows,
    robot: Robot,
    stick: int,
    out: Mapping,
    *,
    travel,
    contact: tuple,
    limits: LoadLimits,
    relax: Mapping | None = None,
) -> None:
    r"""Every hardware row of a touching stick at an in-hand knot (the roll's and the flip's):
    the commanded tip is the touching tip pushed in by the squeeze,
    :math:`p_{tip} = c - r\nu + f_n (1/k_{item} + 1/k_{rod})\nu` (position servos squeeze
    through the item's dent and the rod's bending), then :func:`pose_rows` and
    :func:`load_rows`.

    Args:
        out: the stick model's named outputs at the knot
            (:func:`~hashi_plan.primitives.core.stick_model.stick_function`).
        travel: the platform's travel [m].
        contact: ``(point, normal, normal_force, item_stiffness)``: the item's surface point
            [m], the inward normal, the normal force [N], the item's contact stiffness [N/m].
        limits, relax: as :func:`load_rows` takes them.
    """
    point, normal, fn, item_stiffness = contact
    g = robot.geometry
    compliance = 1.0 / item_stiffness + 1.0 / tip_bending_stiffness(g)
    rows.equal(out["tip"], point - g.sock_radius * normal + fn * compliance * normal)
    pose_rows(rows, joint_ranges(robot.sticks[stick]), travel, out["theta"], out["margins"])
    load_rows(
        rows,
        limits,
        wrench=out["wrench"],
        servo_torque=out["servo_torque"],
        platform_force=out["platform_force"],
        relax=relax,
    )
