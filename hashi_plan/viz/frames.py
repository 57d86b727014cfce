"""What a playback shows, frame by frame: the robot's full configuration, the item, the forces.

:func:`frames_from_plan` and :func:`frames_from_log` resample a plan or an execution log at a
fixed frame rate and complete each frame's configuration: the six actuated joints are
interpolated (linearly, which keeps them within their limits and speeds), and the passive joints
of the four loops are solved by :func:`hashi_plan.robot.configuration.close_loops`, starting
from the previous frame's, so every drawn linkage is closed. Geometry placements come from
Pinocchio's visual geometry model of the URDF. Pure NumPy and Pinocchio: no viewer needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from hashi_plan.errors import InputError
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.configuration import actuated_configuration, close_loops
from hashi_plan.robot.model import Robot


@dataclass(frozen=True)
class Frames:
    """A playback, F frames at ``fps``; world frame, SI units.

    Attributes:
        t: frame times [s], ``(F,)``.
        fps: frames per second [1/s].
        geometry_names: the URDF's visual geometry objects, in Pinocchio's order.
        geometry_shapes: each one's ``(kind, size)``: ``("box", (x, y, z))`` full edges,
            ``("cylinder", (radius, length))`` along its z axis, ``("sphere", (radius,))`` [m].
        geometry_in_world: their placements, ``(F, G, 4, 4)``.
        item_in_world: the item's centre of mass frame, ``(F, 4, 4)``.
        contact_point: where each stick's force acts on the item [m], ``(F, 2, 3)``.
        contact_force: the force each stick applies on the item [N], ``(F, 2, 3)``
            (zero while not in contact).
        sensor_origin: each F/T sensor's origin [m], ``(F, 2, 3)``.
        sensor_wrench: each sensor's reading, force then torque [N, N m], ``(F, 2, 6)``.
        tip_trail: each stick's tip path to draw [m], ``(T, 2, 3)``.
        executed_trail: for a log, the executed tip path [m], ``(F, 2, 3)``; else ``None``.
        plan: the plan (its item, limits and geometry).
    """

    t: NDArray[np.float64]
    fps: float
    geometry_names: tuple[str, ...]
    geometry_shapes: tuple[tuple[str, tuple[float, ...]], ...]
    geometry_in_world: NDArray[np.float64]
    item_in_world: NDArray[np.float64]
    contact_point: NDArray[np.float64]
    contact_force: NDArray[np.float64]
    sensor_origin: NDArray[np.float64]
    sensor_wrench: NDArray[np.float64]
    tip_trail: NDArray[np.float64]
    executed_trail: NDArray[np.float64] | None
    plan: Plan


def frames_from_plan(robot: Robot, plan: Plan, fps: float = 30.0) -> Frames:
    """Resample ``plan`` at ``fps`` for playback."""
    t = _frame_times(plan.t, fps)
    joints = np.stack([_interp(t, plan.t, s.joints) for s in plan.sticks], axis=1)
    return _frames(robot, plan, t, fps, joints, _plan_item(plan, t), _plan_wrench(plan, t), None)


def frames_from_log(robot: Robot, log, fps: float = 30.0) -> Frames:
    """Resample an :class:`~hashi_plan.execute.log.ExecutionLog` at ``fps``: the executed
    joints (the read-back ticks), the simulated item pose and F/T readings where the log has
    them (the sim backend), else the F/T readings the closed loop measured over the periods
    it controlled (a closed-loop run on the servos), the plan's otherwise."""
    plan = log.plan
    executed = log.executed_joints(robot)
    if len(executed) < 2:
        raise InputError(f"the log has {len(executed)} executed samples; playback needs 2")
    samples = log.t[: len(executed)]
    t = _frame_times(samples, fps)
    joints = np.stack([_interp(t, samples, executed[:, k]) for k in (0, 1)], axis=1)
    if log.item_position is not None:
        item = _poses(t, log.t, log.item_position, log.item_quaternion)
    else:
        item = _plan_item(plan, t)
    if log.wrench is not None:
        wrench = np.stack([_interp(t, log.t, log.wrench[:, k]) for k in (0, 1)], axis=1)
    else:
        wrench = _plan_wrench(plan, t)
        trace = log.control
        if trace is not None and len(trace.t) >= 2:
            # each period's mean reading stands for the period before its row's time
            measured = (t >= trace.t[0] - 1.0 / log.rate) & (t <= trace.t[-1])
            stamps = trace.t - 0.5 / log.rate
            wrench[measured] = np.stack(
                [_interp(t[measured], stamps, trace.wrench[:, k]) for k in (0, 1)], axis=1
            )
    return _frames(robot, plan, t, fps, joints, item, wrench, executed_trail=True)


def _frames(robot, plan, t, fps, joints, item, wrench, executed_trail) -> Frames:
    model = robot.pin_model
    geometry = pin.buildGeomFromUrdf(model, str(robot.urdf_path), pin.GeometryType.VISUAL)
    data, geometry_data = model.createData(), pin.GeometryData(geometry)
    base = _poses(t, plan.t, plan.base_position, plan.base_quaternion)
    tip_ids = [model.getFrameId(f"s{k}_tip", pin.FrameType.BODY) for k in (0, 1)]
    placements = np.empty((len(t), len(geometry.geometryObjects), 4, 4))
    tips = np.empty((len(t), 2, 3))
    passive = np.ones(model.nq, bool)
    for name in robot.actuated_joint_names():
        passive[model.joints[model.getJointId(name)].idx_q] = False
    q = None
    for i in range(len(t)):
        start = actuated_configuration(robot, joints[i])
        if q is not None:  # warm start the passive joints from the previous frame
            start[passive] = q[passive]
        q = close_loops(robot, start).q
        pin.framesForwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, geometry_data)
        for g, placement in enumerate(geometry_data.oMg):
            placements[i, g] = base[i] @ placement.homogeneous
        for k in (0, 1):
            tips[i, k] = base[i][:3, :3] @ data.oMf[tip_ids[k]].translation + base[i][:3, 3]
    contact_point = np.stack([_interp(t, plan.t, s.contact_point) for s in plan.sticks], axis=1)
    active = np.stack(
        [np.interp(t, plan.t, s.contact_active.astype(float)) > 0.5 for s in plan.sticks], axis=1
    )
    force = np.stack([_interp(t, plan.t, s.contact_force) for s in plan.sticks], axis=1)
    force[~active] = 0.0
    origin = np.stack([_interp(t, plan.t, s.sensor_origin) for s in plan.sticks], axis=1)
    return Frames(
        t=t,
        fps=fps,
        geometry_names=tuple(g.name for g in geometry.geometryObjects),
        geometry_shapes=tuple(_shape(g.geometry) for g in geometry.geometryObjects),
        geometry_in_world=placements,
        item_in_world=item,
        contact_point=contact_point,
        contact_force=force,
        sensor_origin=origin,
        sensor_wrench=wrench,
        tip_trail=np.stack([s.tip for s in plan.sticks], axis=1),
        executed_trail=tips if executed_trail else None,
        plan=plan,
    )


def _frame_times(t: NDArray, fps: float) -> NDArray[np.float64]:
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number, got {fps}")
    return np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps).clip(max=t[-1])


def _interp(t: NDArray, tp: NDArray, values: NDArray) -> NDArray[np.float64]:
    flat = values.reshape(len(tp), -1)
    out = np.column_stack([np.interp(t, tp, column) for column in flat.T])
    return out.reshape(len(t), *values.shape[1:])


def _poses(t, tp, position, quaternion_wxyz) -> NDArray[np.float64]:
    rotation = Slerp(tp, Rotation.from_quat(quaternion_wxyz, scalar_first=True))(
        np.clip(t, tp[0], tp[-1])
    )
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, :3, :3] = rotation.as_matrix()
    poses[:, :3, 3] = _interp(t, tp, position)
    return poses


def _plan_item(plan: Plan, t) -> NDArray[np.float64]:
    return _poses(t, plan.t, plan.object_position, plan.object_quaternion)


def _plan_wrench(plan: Plan, t) -> NDArray[np.float64]:
    return np.stack([_interp(t, plan.t, s.sensor_wrench) for s in plan.sticks], axis=1)


def _shape(shape) -> tuple[str, tuple[float, ...]]:
    """The kind and size of a visual geometry (the URDF's primitives: box, cylinder, sphere)."""
    kind = type(shape).__name__
    if kind == "Box":
        return "box", tuple(2.0 * float(h) for h in shape.halfSide)
    if kind == "Cylinder":
        return "cylinder", (float(shape.radius), 2.0 * float(shape.halfLength))
    if kind == "Sphere":
        return "sphere", (float(shape.radius),)
    raise InputError(f"visual geometry {kind} is not drawn; valid: Box, Cylinder, Sphere")
