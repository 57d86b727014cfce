r"""How much squeeze the sensors' measuring range leaves at each knot of a plan: the ceiling the
loop looks ahead to.

A press adds :math:`\Delta` newtons of squeeze along each contact normal :math:`n`. The
stick model is linear in the contact force (:mod:`~hashi_plan.control.estimator`), so each
sensor then reads

.. math::

    w(\Delta) = w_{plan} + \Delta\, J n,

with :math:`w_{plan}` the plan's own reading at that knot (its rod's motion included) and
:math:`J` the model's Jacobian in the force at the knot's joints. Every channel must stay
within :math:`h` times its range :math:`r` (:data:`~hashi_plan.control.squeeze.HEADROOM`):
:math:`|w_i + \Delta g_i| \le h r_i` with :math:`g = J n`, which bounds :math:`\Delta`
above by :math:`(h r_i - w_i)/g_i` where :math:`g_i > 0` and by :math:`(-h r_i - w_i)/g_i`
where :math:`g_i < 0`. The least over both sensors' twelve channels is the squeeze a press
may add there.

The transport's accelerations load the sensors beyond the touch's load: the feasibility
query's budget holds at the touch, this holds along the whole plan. The loop predicts each
knot just ahead (:data:`~hashi_plan.control.loop.LOOK_AHEAD`) from what the sensors read now
and what the plan changes by then, :math:`w = w_{now} + (w_{plan,j} - w_{plan,now})`, and
takes the least room over them (:func:`room`), so that it has lowered the squeeze before
the load comes: the real grasp reads what the plan does not (an item resting off the line,
a softer one, the servos' lag).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.stick_model import tree_coordinates, wrench_affine_function
from hashi_plan.robot.model import Robot

FloatArray = NDArray[np.float64]


def squeeze_per_newton(
    robot: Robot, plan: Plan, normals: FloatArray, gravity: FloatArray
) -> FloatArray:
    """Each sensor's reading per newton of added squeeze, ``J n``, per knot ``(K, 2, 6)``
    [N/N, N m/N]; ``normals`` ``(K, 2, 3)`` and ``gravity`` ``(K, 3)`` in the gripper
    frame."""
    knots = len(plan.t)
    out = np.empty((knots, 2, 6))
    for stick in (0, 1):
        x = tree_coordinates(robot, stick, plan.sticks[stick].joints).T
        affine = wrench_affine_function(robot, stick).map(knots)
        _, jacobian = affine(x, normals[:, stick].T, gravity.T)
        jacobian = np.asarray(jacobian).reshape(6, knots, 3).transpose(1, 0, 2)
        out[:, stick] = np.einsum("kij,kj->ki", jacobian, normals[:, stick])
    return out


def room(readings: FloatArray, slope: FloatArray, limit: FloatArray) -> FloatArray:
    """The most squeeze [N] that may be added to each row's readings ``(..., 2, 6)``, which
    change by ``slope`` ``(..., 2, 6)`` a newton, with every channel within ``limit``
    ``(6,)``: negative where a reading is past it already (the squeeze to take off)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(
            slope > 0.0,
            (limit - readings) / slope,
            np.where(slope < 0.0, (-limit - readings) / slope, np.inf),
        )
    return bound.reshape(*bound.shape[:-2], -1).min(axis=-1)
