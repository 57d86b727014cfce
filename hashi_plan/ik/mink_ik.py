"""Trajectory IK with mink on the loop-closed MuJoCo model.

The model is :attr:`Robot.mj_model`: the URDF tree with the four loops as site ``connect``
equalities. Each target is reached by differential IK steps (``mink.solve_ik``): a
``FrameTask`` on each tip (position only), the loops as *hard* equality constraints
(``EqualityConstraintTask`` passed as ``constraints``), and the URDF's joint limits
(``ConfigurationLimit``), solved as a QP by daqp or osqp through qpsolvers. Each target starts
from the previous one's solution, so a trajectory is tracked continuously.

It handles what the closed form cannot (a changed geometry, extra tasks such as a stick's
direction); on the HASHI geometry the two must agree, and the tests check that they do.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from qpsolvers.warnings import SparseConversionWarning

from hashi_plan.errors import IKConvergenceError, InputError
from hashi_plan.robot.configuration import actuated_configuration, close_loops, mujoco_qpos
from hashi_plan.robot.model import ACTUATED, Robot

SOLVERS = ("daqp", "osqp")


@dataclass(frozen=True)
class MinkIKResult:
    """Servo trajectory found by mink.

    Attributes:
        joints: per sample and stick (travel [m], pitch [rad], yaw [rad]), ``(K, 2, 3)``.
        tip_residual: largest tip error per sample [m], ``(K,)``.
        loop_residual: largest loop-closure gap per sample [m], ``(K,)``.
        iterations: differential-IK steps taken per sample, ``(K,)``.
    """

    joints: NDArray[np.float64]
    tip_residual: NDArray[np.float64]
    loop_residual: NDArray[np.float64]
    iterations: NDArray[np.int64]


def solve_mink_ik(
    robot: Robot,
    tips_in_gripper: ArrayLike,
    *,
    solver: str = "daqp",
    tolerance: float = 1e-8,
    max_iterations: int = 50,
    initial_joints: ArrayLike | None = None,
) -> MinkIKResult:
    """Servo trajectory for tip targets ``(K, 2, 3)`` in the gripper frame [m].

    Args:
        robot: the loaded robot.
        tips_in_gripper: per sample, both sticks' tip targets [m].
        solver: QP solver for mink, one of :data:`SOLVERS`.
        tolerance: a sample is done when tips and loops are within this [m].
        max_iterations: differential-IK steps allowed per sample.
        initial_joints: joints ``(2, 3)`` to start from; default home (all zero).

    Raises:
        InputError: bad shapes or an unknown solver.
        IKConvergenceError: a sample's residual is above ``tolerance`` after
            ``max_iterations`` steps (e.g. an unreachable target); it names the sample.
    """
    import mink
    import mujoco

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
        mink.FrameTask(f"s{k}_tip", "body", position_cost=1.0, orientation_cost=0.0) for k in (0, 1)
    ]
    loops = mink.EqualityConstraintTask(model, cost=1.0)
    limits = [mink.ConfigurationLimit(model)]
    joint_adr = [[model.joint(f"s{k}_{name}").qposadr[0] for name in ACTUATED] for k in (0, 1)]
    site_pairs = [
        (model.site(f"{loop.name}_site1").id, model.site(f"{loop.name}_site2").id)
        for loop in robot.loops
    ]

    joints, tip_res, loop_res, iters = [], [], [], []
    for index, target in enumerate(targets):
        for k, task in enumerate(tasks):
            task.set_target(mink.SE3.from_translation(target[k]))
        for step in range(max_iterations + 1):
            data = configuration.data
            tip_err = max(np.linalg.norm(data.body(f"s{k}_tip").xpos - target[k]) for k in (0, 1))
            loop_err = max(
                np.linalg.norm(data.site_xpos[a] - data.site_xpos[b]) for a, b in site_pairs
            )
            if max(tip_err, loop_err) < tolerance or step == max_iterations:
                break
            with warnings.catch_warnings():
                # mink builds dense QP matrices; qpsolvers notes that it converts them for osqp,
                # and osqp announces a future default. Neither concerns the result.
                warnings.simplefilter("ignore", SparseConversionWarning)
                warnings.filterwarnings("ignore", category=PendingDeprecationWarning, module="osqp")
                velocity = mink.solve_ik(
                    configuration,
                    tasks,
                    1.0,
                    solver,
                    damping=1e-12,
                    limits=limits,
                    constraints=[loops],
                )
            configuration.integrate_inplace(velocity, 1.0)
            mujoco.mj_kinematics(model, configuration.data)
        if max(tip_err, loop_err) >= tolerance:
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
        iters.append(step)
    return MinkIKResult(np.array(joints), np.array(tip_res), np.array(loop_res), np.array(iters))
