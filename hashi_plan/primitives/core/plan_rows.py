"""One stick's rows of a plan file from solved gripper-frame states: the grasp, the roll and the
flip all turn their solutions into :class:`~hashi_plan.plan.schema.StickTrajectory` here."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from hashi_plan.plan.schema import StickTrajectory
from hashi_plan.primitives.core.stick_model import shaft_stick_function, stick_function
from hashi_plan.robot.model import Robot


def stick_trajectory(
    robot: Robot,
    stick: int,
    *,
    x: ArrayLike,
    force: ArrayLike,
    torsion: ArrayLike,
    normal: ArrayLike,
    surface: ArrayLike,
    gravity: ArrayLike,
    base_position: ArrayLike,
    base_rotation: ArrayLike,
    contact_stiffness: float,
    active: ArrayLike,
    along: float = 0.0,
) -> StickTrajectory:
    """The stick's plan rows at K knots, in the world frame.

    Args:
        x: tree coordinates (travel [m], pivot angles [rad]), ``(K, 3)``.
        force: force on the item [N], gripper frame, ``(K, 3)``; torsion: about the normal
            [N m], ``(K,)``.
        normal: unit contact normal into the item, gripper frame, ``(K, 3)``.
        surface: the undeformed item surface point of the contact [m], gripper frame.
        gravity: the rod's apparent gravity in the gripper frame [m/s^2], ``(K, 3)``.
        base_position, base_rotation: the gripper in the world, ``(K, 3)`` and ``(K, 3, 3)``.
        contact_stiffness: the item's [N/m]: the force acts at the surface point dented by
            :math:`f_n / k`.
        active: whether the stick touches, ``(K,)``.
        along: where the stick touches, up the rod from the tip [m]: 0 on the sock, else on
            its shaft (a shelf, :func:`~hashi_plan.primitives.core.stick_model.
            shaft_stick_function`).
    """
    x, force, normal, surface = (np.asarray(a, dtype=float) for a in (x, force, normal, surface))
    torsion, gravity = np.asarray(torsion, dtype=float), np.asarray(gravity, dtype=float)
    base_position = np.asarray(base_position, dtype=float)
    base_rotation = np.asarray(base_rotation, dtype=float)
    count = len(x)
    # every knot in one call of the stick model mapped over the knots (columns)
    inputs = {
        "x": x.T,
        "xdot": np.zeros((3, count)),
        "f": force.T,
        "tau_n": torsion[None, :],
        "n": normal.T,
        "g_eff": gravity.T,
    }
    model = stick_function(robot, stick)
    if along > 0.0:
        model, inputs["along"] = shaft_stick_function(robot, stick), np.full((1, count), along)
    out = model.map(count)(**inputs)
    column = lambda name: np.asarray(out[name]).T  # noqa: E731  (K, rows)
    sensor_in_gripper = np.asarray(out["sensor_rotation"]).reshape(3, count, 3).transpose(1, 0, 2)
    sensor = Rotation.from_matrix(base_rotation @ sensor_in_gripper)
    joints = np.column_stack([x[:, 0], column("theta")])
    world = lambda v: base_position + np.einsum("kij,kj->ki", base_rotation, v)  # noqa: E731
    turn = lambda v: np.einsum("kij,kj->ki", base_rotation, v)  # noqa: E731
    pressed = np.einsum("ki,ki->k", force, normal) / contact_stiffness
    return StickTrajectory(
        joints=joints,
        ticks=robot.joints_to_ticks(stick, joints),
        tip=world(column("tip")),
        contact_active=np.asarray(active, dtype=bool),
        contact_point=world(surface + pressed[:, None] * normal),
        contact_surface_point=world(surface),
        contact_normal=turn(normal),
        contact_force=turn(force),
        contact_torsion=torsion.copy(),
        sensor_origin=world(column("sensor_origin")),
        sensor_quaternion=sensor.as_quat(scalar_first=True),
        sensor_wrench=column("wrench"),
    )


def extend(old: StickTrajectory, new: StickTrajectory) -> StickTrajectory:
    """``old`` followed by ``new``, whose first knot is ``old``'s last (kept once)."""
    return StickTrajectory(
        **{
            name: np.concatenate([getattr(old, name), getattr(new, name)[1:]])
            for name in StickTrajectory.__dataclass_fields__
        }
    )
