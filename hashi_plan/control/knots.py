"""What the closed loop needs of a plan at each knot, worked out once per plan: the contact
normals and the apparent gravity in the gripper frame, the mass the plan's own forces carry,
the plan's readings and how a newton of added squeeze changes them.

The loop builds these for the plan it starts with, and a re-plan
(:mod:`~hashi_plan.control.replan`) for its new plan, off the loop's period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hashi_plan.control.headroom import squeeze_per_newton
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.robot.model import Robot

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class KnotTables:
    """A plan's per-knot quantities the loop reads (``K`` knots).

    Attributes:
        t: the knot times [s], ``(K,)``.
        lift: the lift's time [s].
        squeeze: the plan's squeeze at the lift [N] (:func:`lift_squeeze`).
        normals: each contact normal, gripper frame [1], ``(K, 2, 3)``.
        normals_in_mount: the same in each stick's pivot frame, where its IK works,
            ``(K, 2, 3)``.
        gravity: the apparent gravity :math:`R^T(g - a)`, gripper frame [m/s^2], ``(K, 3)``.
        planned: the mass the plan's contact forces carry,
            :math:`-(f_0 + f_1) \\cdot (g - a) / |g - a|^2` [kg], ``(K,)``.
        planned_wrench: the plan's sensor readings [N, N m], ``(K, 2, 6)``.
        slope: each reading's change per newton of squeeze added along both normals,
            ``(K, 2, 6)`` (:func:`~hashi_plan.control.headroom.squeeze_per_newton`).
    """

    t: FloatArray
    lift: float
    squeeze: float
    normals: FloatArray
    normals_in_mount: FloatArray
    gravity: FloatArray
    planned: FloatArray
    planned_wrench: FloatArray
    slope: FloatArray

    def knot(self, now: float) -> int:
        """The knot whose interval holds ``now`` [s] (the last one after the plan's end)."""
        return min(int(np.searchsorted(self.t, now, side="right")) - 1, len(self.t) - 1)


def lift_squeeze(plan: Plan) -> float:
    """The plan's squeeze at the lift [N]: the mean of its two contacts' normal forces."""
    knot = plan.phases.index("lift")
    return float(np.mean([s.contact_force[knot] @ s.contact_normal[knot] for s in plan.sticks]))


def knot_tables(robot: Robot, plan: Plan) -> KnotTables:
    """``plan``'s :class:`KnotTables` (it must have a lift)."""
    base_in_world = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()
    world_normals = np.stack([s.contact_normal for s in plan.sticks], axis=1)  # (K, 2, 3)
    normals = np.einsum("kji,ksj->ksi", base_in_world, world_normals)
    apparent = GRAVITY - plan.base_accelerations  # world [m/s^2]
    gravity = np.einsum("kji,kj->ki", base_in_world, apparent)
    carried = -np.einsum("kj,kj->k", sum(s.contact_force for s in plan.sticks), apparent)
    mount_from_gripper = [
        Rotation.from_euler("z", -robot.geometry.mounts[k].yaw).as_matrix() for k in (0, 1)
    ]
    return KnotTables(
        t=np.asarray(plan.t, dtype=float),
        lift=float(plan.t[plan.phases.index("lift")]),
        squeeze=lift_squeeze(plan),
        normals=normals,
        normals_in_mount=np.stack(
            [normals[:, k] @ mount_from_gripper[k].T for k in (0, 1)], axis=1
        ),
        gravity=gravity,
        planned=carried / np.einsum("kj,kj->k", apparent, apparent),
        planned_wrench=np.stack([s.sensor_wrench for s in plan.sticks], axis=1),
        slope=squeeze_per_newton(robot, plan, normals, gravity),
    )
