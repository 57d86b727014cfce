"""Plans in sequence: a grasp played backwards (put down and let go), a free move of the sticks
between two poses, and the concatenation of plans into one.

A grasp reversed in time is a valid put-down: its constraints hold for the reversed trajectory
(positions and forces are the same at each instant, velocities change sign, accelerations and
the quadratic :math:`\\omega\\times I\\omega` do not), so it lowers the item, hands its weight
to the support, releases the squeeze and backs the tips off.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import LimitError, PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan, StickTrajectory
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.primitives.core.stick_model import stick_function, tree_coordinates
from hashi_plan.robot.model import Robot

#: Fastest the arm carries the gripper between two grasps [m/s] (the paper's transport speed).
ARM_SPEED = 0.2
REVERSED = {"approach": "retreat", "close": "open", "squeeze": "release", "lift": "lower"}

#: How far a free move's sock may seem to press into the item before it is refused [m]: a
#: close ends touching the item, where rounding puts the sock a hair either side of its
#: surface (the exact signed distance, :meth:`hashi_plan.items.Item.distance`).
TOUCH_TOLERANCE = 1e-6


def reverse_grasp(plan: Plan) -> Plan:
    """The grasp ``plan`` played backwards: lower, release, open, retreat."""

    def flip(array):
        return np.asarray(array)[::-1].copy()

    sticks = tuple(
        StickTrajectory(**{name: flip(getattr(s, name)) for name in s.__dataclass_fields__})
        for s in plan.sticks
    )
    return replace(
        plan,
        kind="place",
        t=plan.t[-1] - plan.t[::-1],
        phases=tuple(REVERSED.get(p, p) for p in plan.phases[::-1]),
        base_position=flip(plan.base_position),
        base_quaternion=flip(plan.base_quaternion),
        object_position=flip(plan.object_position),
        object_quaternion=flip(plan.object_quaternion),
        object_velocity=-flip(plan.object_velocity),
        object_acceleration=flip(plan.object_acceleration),
        object_angular_velocity=-flip(plan.object_angular_velocity),
        object_angular_acceleration=flip(plan.object_angular_acceleration),
        support_force=flip(plan.support_force),
        support_point=None if plan.support_point is None else flip(plan.support_point),
        base_acceleration=None if plan.base_acceleration is None else flip(plan.base_acceleration),
        sticks=sticks,
    )


def transit(robot: Robot, before: Plan, after: Plan, item: Item, dt: float = 0.05) -> Plan:
    """Move the sticks, touching nothing, from ``before``'s last pose to ``after``'s first, in
    minimum-jerk joint motion at 80 % of the servos' speeds at most; the item rests.

    Raises:
        PlanningError: a sock would pass through the item on the way.
    """
    start = np.stack([s.joints[-1] for s in before.sticks])
    goal = np.stack([s.joints[0] for s in after.sticks])
    return free_motion(robot, start, goal, after, 0, item, dt, "transit")


def free_motion(
    robot: Robot,
    start: np.ndarray,
    goal: np.ndarray,
    template: Plan,
    at: int,
    item: Item,
    dt: float = 0.05,
    phase: str = "transit",
    *,
    straight: bool = False,
    base_goal: np.ndarray | None = None,
) -> Plan:
    """Move the sticks, touching nothing, from joints ``start`` to ``goal`` (``(2, 3)``) in
    minimum-jerk motion at 80 % of the servos' speeds at most, with the item (resting) and the
    contact normals of ``template``'s knot ``at``.

    Args:
        straight: move each tip on the straight line between its two ends (joints from the
            inverse kinematics at each knot), not along a straight line in joint space; a
            sock that approaches a contact along its normal then stays at the contact's height.
        base_goal: where the arm takes the gripper meanwhile, world [m], on a minimum-jerk
            straight line at most :data:`ARM_SPEED` from ``template``'s base at ``at``
            (``None``: the gripper stays there).

    Raises:
        PlanningError: a sock would pass through the item on the way, or a straight path
            leaves a stick's workspace.
    """
    g = robot.geometry
    speeds = np.array([g.platform_speed, g.horn_servo_speed, g.horn_servo_speed]) * 0.8
    base0 = template.base_position[at]
    travel = 0.0 if base_goal is None else float(np.linalg.norm(base_goal - base0))
    duration = max(
        0.3, 1.875 * max(float(np.max(np.abs(goal - start) / speeds)), travel / ARM_SPEED) * 1.05
    )
    n = int(np.ceil(duration / dt))
    tau = np.linspace(0.0, 1.0, n + 1)
    ramp = min_jerk(tau)[0]
    if straight:  # the joints' path bends: slow down if a servo would exceed its share
        joints = _straight_joints(robot, start, goal, ramp, phase)
        peak = float(np.max(np.abs(np.diff(joints, axis=0)) / (dt * speeds)))
        if peak > 1.0:
            n = int(np.ceil(n * peak))
            tau = np.linspace(0.0, 1.0, n + 1)
            ramp = min_jerk(tau)[0]
            joints = _straight_joints(robot, start, goal, ramp, phase)
    else:
        joints = start[None] + ramp[:, None, None] * (goal - start)[None]
    period = n * dt
    if base_goal is None:
        bases = np.tile(base0, (n + 1, 1))
        base_accelerations = np.zeros((n + 1, 3))
    else:
        bases = base0 + ramp[:, None] * (base_goal - base0)
        jerk_acc = min_jerk(tau, period)[2]
        base_accelerations = jerk_acc[:, None] * (base_goal - base0)
    r_wg = Rotation.from_quat(template.base_quaternion[at], scalar_first=True).as_matrix()
    centre = template.object_position[at]
    r_wi = Rotation.from_quat(template.object_quaternion[at], scalar_first=True).as_matrix()
    gravity_g = (GRAVITY - base_accelerations) @ r_wg  # apparent, per knot
    sticks = []
    for k in (0, 1):
        fn = stick_function(robot, k)
        normal = template.sticks[k].contact_normal[at]
        rows = {"tip": [], "origin": [], "quat": [], "wrench": []}
        for q, base, gravity in zip(joints[:, k], bases, gravity_g, strict=True):
            x = tree_coordinates(robot, k, q)
            out = fn(x, np.zeros(3), np.zeros(3), 0.0, r_wg.T @ normal, gravity)
            tip = base + r_wg @ np.asarray(out[0]).ravel()
            # the sock may touch the item (a close ends touching it), not go into it
            if item.distance(r_wi.T @ (tip - centre)) < g.sock_radius - TOUCH_TOLERANCE:
                raise PlanningError(
                    f"the free move ({phase}) would push stick {k}'s sock into the {item.name}",
                    limit="clearance",
                )
            rows["tip"].append(tip)
            rows["origin"].append(base + r_wg @ np.asarray(out[11]).ravel())
            rotation = Rotation.from_matrix(r_wg @ np.asarray(out[10]))
            rows["quat"].append(rotation.as_quat(scalar_first=True))
            rows["wrench"].append(np.asarray(out[3]).ravel())
        count = len(tau)
        old = template.sticks[k]
        sticks.append(
            StickTrajectory(
                joints=joints[:, k].copy(),
                ticks=robot.joints_to_ticks(k, joints[:, k]),
                tip=np.array(rows["tip"]),
                contact_active=np.zeros(count, bool),
                contact_point=np.tile(old.contact_point[at], (count, 1)),
                contact_surface_point=np.tile(old.contact_surface_point[at], (count, 1)),
                contact_normal=np.tile(normal, (count, 1)),
                contact_force=np.zeros((count, 3)),
                contact_torsion=np.zeros(count),
                sensor_origin=np.array(rows["origin"]),
                sensor_quaternion=np.array(rows["quat"]),
                sensor_wrench=np.array(rows["wrench"]),
            )
        )
    count = len(tau)
    still = np.zeros((count, 3))
    return replace(
        template,
        kind=phase,
        t=tau * period,
        phases=(phase,) * count,
        base_position=bases,
        base_quaternion=np.tile(template.base_quaternion[at], (count, 1)),
        object_position=np.tile(centre, (count, 1)),
        object_quaternion=np.tile(template.object_quaternion[at], (count, 1)),
        object_velocity=still,
        object_acceleration=still.copy(),
        object_angular_velocity=still.copy(),
        object_angular_acceleration=still.copy(),
        support_force=np.tile(-item.mass * GRAVITY, (count, 1)),
        support_point=np.tile(template.support_points[at], (count, 1)),
        base_acceleration=(
            None if template.base_acceleration is None and base_goal is None else base_accelerations
        ),
        sticks=(sticks[0], sticks[1]),
    )


def _straight_joints(
    robot: Robot, start: np.ndarray, goal: np.ndarray, ramp: np.ndarray, phase: str
) -> np.ndarray:
    """Joints ``(n, 2, 3)`` moving each tip along the straight line between its ends."""
    out = np.empty((len(ramp), 2, 3))
    for k in (0, 1):
        stick = robot.sticks[k]
        a, b = stick.fk(start[k]), stick.fk(goal[k])
        try:
            out[:, k] = stick.ik(a[None] + ramp[:, None] * (b - a)[None])
        except LimitError as err:
            raise PlanningError(
                f"the {phase} moves stick {k}'s tip out of its workspace: {err}", limit="workspace"
            ) from err
    out[0], out[-1] = start, goal
    return out


def concatenate(plans: list[Plan], kind: str, *, records: Plan | None = None) -> Plan:
    """One plan of ``plans`` in order; each starts where the one before ends (that shared
    knot is kept once). Its item, geometry, limits, solver and options are ``records``'
    (default: the last plan's)."""
    first = plans[0]
    out = {
        "t": [first.t],
        "phases": list(first.phases),
    }
    arrays = (
        "base_position",
        "base_quaternion",
        "object_position",
        "object_quaternion",
        "object_velocity",
        "object_acceleration",
        "object_angular_velocity",
        "object_angular_acceleration",
        "support_force",
    )
    for name in arrays:
        out[name] = [getattr(first, name)]
    points = any(p.support_point is not None for p in plans)
    out["support_point"] = [first.support_points]
    accelerations = any(p.base_acceleration is not None for p in plans)
    out["base_acceleration"] = [first.base_accelerations]
    sticks = [{n: [getattr(s, n)] for n in s.__dataclass_fields__} for s in first.sticks]
    end = first.t[-1]
    for plan in plans[1:]:
        joint_jump = max(
            float(np.max(np.abs(plan.sticks[k].joints[0] - sticks[k]["joints"][-1][-1])))
            for k in (0, 1)
        )
        if joint_jump > 1e-6:
            raise PlanningError(f"plans do not join: the joints jump by {joint_jump:.3g}")
        out["t"].append(end + plan.t[1:] - plan.t[0])
        out["phases"] += list(plan.phases[1:])
        for name in arrays:
            out[name].append(getattr(plan, name)[1:])
        out["support_point"].append(plan.support_points[1:])
        out["base_acceleration"].append(plan.base_accelerations[1:])
        for k in (0, 1):
            for n in sticks[k]:
                sticks[k][n].append(getattr(plan.sticks[k], n)[1:])
        end = out["t"][-1][-1]
    return replace(
        plans[-1] if records is None else records,
        kind=kind,
        t=np.concatenate(out["t"]),
        phases=tuple(out["phases"]),
        **{name: np.concatenate(out[name]) for name in arrays},
        support_point=np.concatenate(out["support_point"]) if points else None,
        base_acceleration=np.concatenate(out["base_acceleration"]) if accelerations else None,
        sticks=tuple(
            StickTrajectory(**{n: np.concatenate(v) for n, v in s.items()}) for s in sticks
        ),
    )
