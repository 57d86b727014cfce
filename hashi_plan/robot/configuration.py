"""Full configurations of the loop-closed models, from the six actuated joint values.

A configuration ``q`` of the Pinocchio model holds every joint of the URDF tree: per stick the
actuated platform and horn joints, and the passive pivot and ball joints. The loops fix the
passive joints up to each linkage's idle spin about its own axis. :func:`close_loops` finds them
by Gauss-Newton on the loop residual, using Pinocchio's constraint Jacobians; the idle spins take
the minimum-norm step, so they stay where they start.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hashi_plan.errors import InputError, LoopClosureError
from hashi_plan.robot.model import ACTUATED, Robot
from hashi_plan.robot.mujoco_model import site_names


@dataclass(frozen=True)
class ClosedConfiguration:
    """A configuration of the Pinocchio model and how well it closes the loops.

    Attributes:
        q: joint positions of the Pinocchio model, shape ``(nq,)``.
        residual: largest loop-closure gap over the four loops [m].
        iterations: Gauss-Newton iterations taken.
    """

    q: NDArray[np.float64]
    residual: float
    iterations: int


def joint_index(robot: Robot, name: str) -> int:
    """Index of a 1-DOF joint of the Pinocchio model in ``q``."""
    model = robot.pin_model
    if not model.existJointName(name):
        raise InputError(f"no joint {name!r}; joints: {list(model.names)[1:]}")
    return int(model.joints[model.getJointId(name)].idx_q)


def actuated_configuration(robot: Robot, joints: ArrayLike) -> NDArray[np.float64]:
    """Pinocchio ``q`` with the actuated joints set and every passive joint at zero.

    Args:
        joints: shape ``(2, 3)``: per stick (travel [m], pitch [rad], yaw [rad]).
    """
    values = np.asarray(joints, dtype=float)
    if values.shape != (2, 3):
        raise InputError(f"joints must have shape (2, 3) (stick, joint), got {values.shape}")
    q = np.zeros(robot.pin_model.nq)
    for stick in (0, 1):
        for name, value in zip(ACTUATED, values[stick], strict=True):
            q[joint_index(robot, f"s{stick}_{name}")] = value
    return q


def loop_residuals(robot: Robot, q: ArrayLike) -> NDArray[np.float64]:
    """World-frame gap ``p1 - p2`` of each loop closure, shape ``(n_loops, 3)`` [m]."""
    import pinocchio as pin

    model = robot.pin_model
    data = model.createData()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateFramePlacements(model, data)
    out = []
    for loop in robot.loops:
        p1 = data.oMf[model.getFrameId(loop.frame1, pin.BODY)].translation
        p2 = data.oMf[model.getFrameId(loop.frame2, pin.BODY)].translation
        out.append(p1 - p2)
    return np.array(out)


def close_loops(
    robot: Robot,
    q0: ArrayLike,
    *,
    fixed: Iterable[str] | None = None,
    tol: float = 1e-12,
    max_iterations: int = 30,
) -> ClosedConfiguration:
    """Move the free joints of ``q0`` until every loop closes.

    Each step solves ``J_free dq = -r`` in the least-squares, minimum-norm sense, where ``r``
    stacks the loop gaps and ``J_free`` their Pinocchio constraint Jacobian
    (``LOCAL_WORLD_ALIGNED``) restricted to the free joints.

    Args:
        q0: starting configuration, shape ``(nq,)``.
        fixed: joint names held at their values in ``q0``; defaults to the six actuated joints.
        tol: stop when the largest gap is below this [m].
        max_iterations: Gauss-Newton iterations at most.

    Raises:
        LoopClosureError: the gap is still above ``tol`` after ``max_iterations``.
    """
    import pinocchio as pin

    model = robot.pin_model
    data = model.createData()
    datas = [c.createData() for c in robot.pin_constraints]
    names = robot.actuated_joint_names() if fixed is None else list(fixed)
    held = {joint_index(robot, name) for name in names}
    free = np.array([i for i in range(model.nv) if i not in held])
    q = np.array(q0, dtype=float)
    residual = np.inf
    for iteration in range(max_iterations + 1):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        gaps, rows = [], []
        for constraint, cdata in zip(robot.pin_constraints, datas, strict=True):
            constraint.calc(model, data, cdata)
            gaps.append(cdata.oMc1.translation - cdata.oMc2.translation)
            rows.append(pin.getConstraintJacobian(model, data, constraint, cdata))
        r = np.concatenate(gaps)
        residual = float(np.max(np.abs(r)))
        if residual < tol:
            return ClosedConfiguration(q=q, residual=residual, iterations=iteration)
        if iteration == max_iterations:
            break
        jacobian = np.vstack(rows)[:, free]
        step = np.linalg.lstsq(jacobian, -r, rcond=None)[0]
        dq = np.zeros(model.nv)
        dq[free] = step
        q = pin.integrate(model, q, dq)
    raise LoopClosureError(
        f"loops did not close: largest gap {residual:.3g} m after {max_iterations} iterations "
        f"(tolerance {tol:.1g} m)"
    )


def frame_position(robot: Robot, q: ArrayLike, frame: str) -> NDArray[np.float64]:
    """Position of a named frame of the Pinocchio model in the gripper frame [m]."""
    import pinocchio as pin

    model = robot.pin_model
    if not model.existFrame(frame, pin.BODY):
        raise InputError(f"no frame {frame!r} in the model")
    data = model.createData()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    return pin.updateFramePlacement(
        model, data, model.getFrameId(frame, pin.BODY)
    ).translation.copy()


def pinocchio_q(robot: Robot, qpos: ArrayLike) -> NDArray[np.float64]:
    """The Pinocchio ``q`` of a MuJoCo ``qpos`` (the inverse of :func:`mujoco_qpos`)."""
    import mujoco

    mj = robot.mj_model
    qpos = np.asarray(qpos, dtype=float)
    q = np.zeros(robot.pin_model.nq)
    for j in range(mj.njnt):
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j)
        q[joint_index(robot, name)] = qpos[mj.jnt_qposadr[j]]
    return q


def mujoco_qpos(robot: Robot, q: ArrayLike) -> NDArray[np.float64]:
    """The MuJoCo ``qpos`` of the same configuration, matching joints by name."""
    import mujoco

    mj = robot.mj_model
    q = np.asarray(q, dtype=float)
    qpos = np.zeros(mj.nq)
    for j in range(mj.njnt):
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j)
        qpos[mj.jnt_qposadr[j]] = q[joint_index(robot, name)]
    return qpos


def mujoco_positions(robot: Robot, q: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """MuJoCo world positions of every body and loop site at a Pinocchio configuration [m]."""
    import mujoco

    mj = robot.mj_model
    data = mujoco.MjData(mj)
    data.qpos[:] = mujoco_qpos(robot, q)
    mujoco.mj_kinematics(mj, data)
    out = {mj.body(i).name: data.xpos[i].copy() for i in range(mj.nbody)}
    for loop in robot.loops:
        for name in site_names(loop):
            out[name] = data.site(name).xpos.copy()
    return out
