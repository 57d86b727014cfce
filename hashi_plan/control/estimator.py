r"""Each contact's force from its stick's F/T reading: the estimator of the squeeze controller.

The sensor reads the load on the stick below it (the stick model,
:mod:`hashi_plan.primitives.core.stick_model`): with the rod at rest,

.. math::

    w = w_0(x, g_{eff}) + J(x, n)\, f, \qquad
    J = \begin{bmatrix} -R_S^T \\ -R_S^T [p_c - p_s]_\times \end{bmatrix},

the rod's weight :math:`w_0` and the contact force :math:`f` (stick on item, gripper frame)
at the contact point :math:`p_c`, :math:`R_S, p_s` the sensor's frame. Both are the stick
model's own expression (``wrench_affine_function``: its value at no force and its Jacobian
in the force), evaluated at the stick's measured joints; the model is linear in :math:`f`, so
the two give it exactly.

Six readings, three unknowns: the force is the least-squares solution weighted by each
channel's resolution (one count: 48.8 mN of force, 0.244 mN m of torque). The torque
channels see a tip force through the stick's lever, about 0.21 m, so they resolve it to about
1.2 mN a count, forty times finer than the force channels; the weighting lets them carry the
estimate. The torsion about the normal is left out: the soft-finger moment is a fraction of a
millimetre times the squeeze, below a count.

From the force: the normal part :math:`f_n = f \cdot n`, the tangential
:math:`f_t = |f - f_n n|`, and the friction use :math:`f_t / (\mu f_n)` against the belief's
friction: what the controller acts on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hashi_plan.control.sensor import SensorModel
from hashi_plan.primitives.core.stick_model import tree_coordinates, wrench_affine_function
from hashi_plan.robot.model import Robot

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ContactEstimate:
    """A contact's estimated load, rows per sample.

    Attributes:
        force: the stick's force on the item, gripper frame [N], ``(T, 3)``.
        normal: its part along the contact normal [N], ``(T,)`` (the squeeze).
        tangential: the size of its part across the normal [N], ``(T,)``.
        friction_use: ``tangential / (mu normal)`` [1], ``(T,)`` (``inf`` where the normal
            force is not positive).
    """

    force: FloatArray
    normal: FloatArray
    tangential: FloatArray
    friction_use: FloatArray


def estimate_contact(
    robot: Robot,
    stick: int,
    joints: FloatArray,
    wrenches: FloatArray,
    normals: FloatArray,
    gravity: FloatArray,
    mu: float,
    sensor: SensorModel | None = None,
) -> ContactEstimate:
    """The contact force of ``stick`` from its readings.

    Args:
        robot: the robot.
        stick: 0 or 1.
        joints: the stick's measured joints (travel [m], pitch, yaw [rad]), ``(T, 3)``.
        wrenches: its sensor's readings (force then torque, sensor frame), ``(T, 6)``
            [N, N m].
        normals: the contact normals into the item, gripper frame, ``(T, 3)``.
        gravity: the apparent gravity ``R^T (g - a)``, gripper frame [m/s^2], ``(T, 3)`` or
            ``(3,)``.
        mu: the friction coefficient the use is counted against (the belief's, with or
            without the margin).
        sensor: the sensor whose counts weight the channels.
    """
    sensor = sensor or SensorModel()
    joints, wrenches = np.atleast_2d(joints), np.atleast_2d(wrenches)
    normals = np.atleast_2d(normals)
    n = len(joints)
    gravity = np.broadcast_to(gravity, (n, 3))
    x = tree_coordinates(robot, stick, joints).T
    # one column: the function itself (a map is built anew per call, which costs more than
    # the evaluation a controller period needs)
    affine = wrench_affine_function(robot, stick)
    if n > 1:
        affine = affine.map(n)
    w0, jacobian = affine(x, normals.T, gravity.T)
    w0 = np.asarray(w0).T  # (T, 6)
    jacobian = np.asarray(jacobian).reshape(6, n, 3).transpose(1, 0, 2)  # (T, 6, 3)
    weight = 1.0 / sensor.resolution
    lhs = jacobian * weight[None, :, None]
    rhs = (wrenches - w0) * weight[None, :]
    # every row's least squares at once, through its QR factors
    q, r = np.linalg.qr(lhs)
    force = np.linalg.solve(r, np.einsum("tij,ti->tj", q, rhs)[..., None])[..., 0]
    normal = np.sum(force * normals, axis=1)
    tangential = np.linalg.norm(force - normal[:, None] * normals, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.where(normal > 0.0, tangential / (mu * normal), np.inf)
    return ContactEstimate(force, normal, tangential, use)
