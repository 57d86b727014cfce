"""Trajectory IK with mink on the loop-closed MuJoCo model.

The model is :attr:`Robot.mj_model`: the URDF tree with the four loops as site ``connect``
equalities. Each target is reached by differential IK steps (``mink.solve_ik``): a
``FrameTask`` on each tip (position only), the loops as *hard* equality constraints
(``EqualityConstraintTask`` passed as ``constraints``), and the URDF's joint limits
(``ConfigurationLimit``), solved as a QP by daqp or osqp through qpsolvers. Each target starts
from the previous one's solution, so a trajectory is tracked continuously.

It handles what the closed form cannot: a changed geometry; targets on the sticks' directions
(:class:`~hashi_plan.ik.axis_task.StickAxisTask`) beside the tips, an over-determined request
that the task costs settle as soft priorities; and tracking at a control rate, one step per
sample, each step bounded by the servos' speeds (``VelocityLimit``). On the HASHI geometry,
with tip targets only, mink and the closed form must agree, and the tests check that they do.

When every target can be met (tips only), a sample is done once tips and loops are within
``tolerance``; with axis targets it is done once the step is below ``tolerance`` (the
least-squares compromise), and the residuals are reported, not raised. The loops are hard
constraints in every mode: a gap above ``tolerance`` is always an error.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from qpsolvers.warnings import SparseConversionWarning

from hashi_plan.errors import IKConvergenceError, InputError
from hashi_plan.robot.configuration import (
    actuated_configuration,
    close_loops,
    mujoco_qpos,
    pinocchio_q,
)
from hashi_plan.robot.model import ACTUATED, Robot

SOLVERS = ("daqp", "osqp")


@dataclass(frozen=True)
class MinkIKResult:
    """Servo trajectory found by mink.

    Attributes:
        joints: per sample and stick (travel [m], pitch [rad], yaw [rad]), ``(K, 2, 3)``.
        tip_residual: largest tip error per sample [m], ``(K,)``.
        loop_residual: largest loop-closure gap per sample [m], ``(K,)``.
        axis_residual: largest |a - a*| of the axis targets per sample (0 without), ``(K,)``.
        iterations: differential-IK steps taken per sample, ``(K,)``.
    """

    joints: NDArray[np.float64]
    tip_residual: NDArray[np.float64]
    loop_residual: NDArray[np.float64]
    axis_residual: NDArray[np.float64]
    iterations: NDArray[np.int64]


def solve_mink_ik(
    robot: Robot,
    tips_in_gripper: ArrayLike,
    *,
    axes_in_gripper: ArrayLike | None = None,
    tip_cost: float = 1.0,
    axis_cost: float = 1.0,
    rate: float | None = None,
    solver: str = "daqp",
    tolerance: float = 1e-8,
    max_iterations: int = 50,
    initial_joints: ArrayLike | None = None,
) -> MinkIKResult:
    """Servo trajectory for tip targets ``(K, 2, 3)`` in the gripper frame [m].

    Args:
        robot: the loaded robot.
        tips_in_gripper: per sample, both sticks' tip targets [m].
        axes_in_gripper: optional per sample, both sticks' direction targets ``(K, 2, 3)``
            (pivot toward tip; normalised).
        tip_cost: weight of the tip tasks [1/m].
        axis_cost: weight of the axis tasks (a difference of unit vectors).
        rate: tracking mode: one differential step of ``1 / rate`` seconds per sample [Hz],
            each joint within its servo's no-load speed; the residuals say how well it kept up.
        solver: QP solver for mink, one of :data:`SOLVERS`.
        tolerance: a sample is done when tips and loops are within this [m] (with axis
            targets: when the step is below it); the loops must always close within it.
            Default 1e-8 m.
        max_iterations: differential-IK steps allowed per sample (1 in tracking mode).
        initial_joints: joints ``(2, 3)`` to start from; default home (all zero).

    Raises:
        InputError: bad shapes or an unknown solver.
        IKConvergenceError: a sample's residual is above ``tolerance`` after
            ``max_iterations`` steps (e.g. an unreachable target); it names the sample.
    """
    import mink

    from hashi_plan.ik.axis_task import StickAxisTask

    if solver not in SOLVERS:
        raise InputError(f"unknown QP solver {solver!r}; valid: {SOLVERS}")
    targets = np.asarray(tips_in_gripper, dtype=float)
    if targets.ndim != 3 or targets.shape[1:] != (2, 3) or not np.all(np.isfinite(targets)):
        raise InputError(f"tips must be a finite array of shape (K, 2, 3), got {targets.shape}")
    model = robot.mj_model
    start = np.zeros((2, 3)) if initial_joints is None else np.asarray(initial_joints, float)
    closed = close_loops(robot, actuated_configuration(robot, start))
    configuration = mink.Configuration(model, mujoco_qpos(robot, closed.q))
    tasks = [
        mink.FrameTask(f"s{k}_tip", "body", position_cost=tip_cost, orientation_cost=0.0)
        for k in (0, 1)
    ]
    axis_tasks = []
    if axes_in_gripper is not None:
        axes = np.asarray(axes_in_gripper, dtype=float)
        if axes.shape != targets.shape or not np.all(np.isfinite(axes)):
            raise InputError(f"axes must be finite and of shape {targets.shape}, got {axes.shape}")
        axis_tasks = [StickAxisTask(model, f"s{k}_stick", axis_cost) for k in (0, 1)]
    loops = mink.EqualityConstraintTask(model, cost=1.0)
    limits = [mink.ConfigurationLimit(model)]
    dt = 1.0
    if rate is not None:
        if not (np.isfinite(rate) and rate > 0):
            raise InputError(f"rate must be a positive number of Hz, got {rate}")
        dt, max_iterations = 1.0 / rate, 1
        g = robot.geometry
        speeds = {"platform": g.platform_speed}
        speeds.update({name: g.horn_servo_speed for name in ACTUATED if name != "platform"})
        limits.append(
            mink.VelocityLimit(
                model, {f"s{k}_{name}": speeds[name] for k in (0, 1) for name in ACTUATED}
            )
        )
    joint_adr = [[model.joint(f"s{k}_{name}").qposadr[0] for name in ACTUATED] for k in (0, 1)]
    site_pairs = [
        (model.site(f"{loop.name}_site1").id, model.site(f"{loop.name}_site2").id)
        for loop in robot.loops
    ]

    joints, tip_res, loop_res, axis_res, iters = [], [], [], [], []
    for index, target in enumerate(targets):
        for k, task in enumerate(tasks):
            task.set_target(mink.SE3.from_translation(target[k]))
        for k, task in enumerate(axis_tasks):
            task.set_target(axes[index, k])
        moved = np.inf
        for step in range(max_iterations + 1):
            data = configuration.data
            tip_err = max(np.linalg.norm(data.body(f"s{k}_tip").xpos - target[k]) for k in (0, 1))
            loop_err = max(
                np.linalg.norm(data.site_xpos[a] - data.site_xpos[b]) for a, b in site_pairs
            )
            settled = moved < tolerance if axis_tasks else tip_err < tolerance
            if (settled and loop_err < tolerance) or step == max_iterations:
                break
            with warnings.catch_warnings():
                # mink builds dense QP matrices; qpsolvers notes that it converts them for osqp,
                # and osqp announces a future default. Neither concerns the result.
                warnings.simplefilter("ignore", SparseConversionWarning)
                warnings.filterwarnings("ignore", category=PendingDeprecationWarning, module="osqp")
                velocity = mink.solve_ik(
                    configuration,
                    [*tasks, *axis_tasks],
                    dt,
                    solver,
                    damping=1e-12,
                    limits=limits,
                    constraints=[loops],
                )
            configuration.integrate_inplace(velocity, dt)
            moved = float(np.max(np.abs(velocity))) * dt
            if rate is not None:
                # The step is linearised, so the loops open to second order in it. Close them
                # again by the passive joints alone: the servos' step stays within its speeds.
                closed = close_loops(robot, pinocchio_q(robot, configuration.q))
                configuration.update(mujoco_qpos(robot, closed.q))
        soft = axis_tasks or rate is not None  # residuals reported, not raised
        if loop_err >= tolerance or (not soft and tip_err >= tolerance):
            raise IKConvergenceError(
                f"mink did not reach sample {index}: tip error {tip_err:.3g} m, loop gap "
                f"{loop_err:.3g} m after {max_iterations} steps (tolerance {tolerance:.1g} m)",
                index=index,
                residual=max(tip_err, loop_err),
                tolerance=tolerance,
            )
        joints.append([[configuration.q[a] for a in adr] for adr in joint_adr])
        tip_res.append(tip_err)
        loop_res.append(loop_err)
        axis_res.append(
            max(np.linalg.norm(t.compute_error(configuration)) for t in axis_tasks)
            if axis_tasks
            else 0.0
        )
        iters.append(step)
    return MinkIKResult(
        np.array(joints), np.array(tip_res), np.array(loop_res), np.array(axis_res), np.array(iters)
    )
