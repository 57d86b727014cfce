"""Tip trajectories -> servo trajectories, in closed form (default) or with mink.

Example:
    >>> joints = trajectory_ik(robot, tips_in_gripper)                  # closed form
    >>> joints = trajectory_ik(robot, tips_in_gripper, method="mink")   # differential IK
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hashi_plan.errors import InputError
from hashi_plan.ik.mink_ik import IKConvergenceError, MinkIKResult, solve_mink_ik
from hashi_plan.robot.model import Robot

METHODS = ("closed_form", "mink")


def trajectory_ik(
    robot: Robot, tips_in_gripper: ArrayLike, *, method: str = "closed_form", **options
) -> NDArray[np.float64]:
    """Servo joints ``(K, 2, 3)`` (travel [m], pitch [rad], yaw [rad]) for tip targets
    ``(K, 2, 3)`` in the gripper frame [m].

    Args:
        robot: the loaded robot.
        tips_in_gripper: per sample, both sticks' tip targets [m].
        method: ``"closed_form"`` (exact, vectorised) or ``"mink"``.
        **options: passed to :func:`~hashi_plan.ik.mink_ik.solve_mink_ik` for ``"mink"``.

    Raises:
        InputError: an unknown method or bad shape.
        LimitError: (closed form) a target beyond a limit, naming it.
        IKConvergenceError: (mink) a target not reached within the tolerance.
    """
    tips = np.asarray(tips_in_gripper, dtype=float)
    if tips.ndim != 3 or tips.shape[1:] != (2, 3):
        raise InputError(f"tips must have shape (K, 2, 3), got {tips.shape}")
    if method == "closed_form":
        return np.stack(
            [robot.sticks[k].ik(robot.tip_in_mount(k, tips[:, k])) for k in (0, 1)], axis=1
        )
    if method == "mink":
        return solve_mink_ik(robot, tips, **options).joints
    raise InputError(f"unknown IK method {method!r}; valid methods: {METHODS}")


__all__ = ["METHODS", "IKConvergenceError", "MinkIKResult", "solve_mink_ik", "trajectory_ik"]
