"""A mink task on a stick's direction: the unit vector from its pivot along the stick.

mink's ``FrameTask`` constrains a full orientation, three degrees of freedom, but a HASHI stick
has two (the pivot is a Cardan pair; its spin is not modelled), so a frame orientation target
would fight the model. This task asks only for the direction (written by hand: mink has no
direction task).

Residual, in the world frame: ``e(q) = a(q) - a*``, where ``a = R_stick(q) z`` is the stick
body's z axis (along the stick, toward the tip) and ``a*`` the unit target. Its Jacobian
follows from ``da/dt = omega x a = -[a]x omega`` with ``omega = J_rot(q) v``:
``J = -[a]x J_rot``, ``J_rot`` being MuJoCo's rotational Jacobian of the stick body.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hashi_plan.errors import InputError


class StickAxisTask(mink.Task):
    """Point the body ``body``'s z axis along a target direction (world frame).

    Args:
        model: the MuJoCo model.
        body: body name, e.g. ``"s0_stick"``.
        cost: weight of the residual [1/1, it is a difference of unit vectors].
        gain: fraction of the error removed per step (1: all).
    """

    def __init__(self, model: mujoco.MjModel, body: str, cost: float, gain: float = 1.0) -> None:
        super().__init__(cost=np.full(3, cost), gain=gain)
        self.body_id = model.body(body).id
        self.target: NDArray[np.float64] | None = None

    def set_target(self, direction: ArrayLike) -> None:
        """Set the target direction (any non-zero length; it is normalised)."""
        direction = np.asarray(direction, dtype=float)
        norm = np.linalg.norm(direction)
        if direction.shape != (3,) or not np.isfinite(norm) or norm < 1e-12:
            raise InputError(f"a stick axis target must be a non-zero 3-vector, got {direction}")
        self.target = direction / norm

    def axis(self, configuration: mink.Configuration) -> NDArray[np.float64]:
        """The current direction ``a(q)`` (world)."""
        return configuration.data.xmat[self.body_id].reshape(3, 3)[:, 2].copy()

    def compute_error(self, configuration: mink.Configuration) -> NDArray[np.float64]:
        if self.target is None:
            raise InputError("StickAxisTask has no target: call set_target first")
        return self.axis(configuration) - self.target

    def compute_jacobian(self, configuration: mink.Configuration) -> NDArray[np.float64]:
        model, data = configuration.model, configuration.data
        jac_rot = np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, data, None, jac_rot, self.body_id)
        a = self.axis(configuration)
        skew = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        return -skew @ jac_rot
