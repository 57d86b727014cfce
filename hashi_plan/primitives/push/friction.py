r"""A turning item's sliding on the support, and the two socks' forces that carry it
(:mod:`~hashi_plan.primitives.push.turn` plans the push on them).

The socks fix the item's motion; what the mechanics decides is whether they can: pushing
only, within their friction cones, against the support.

**The support's friction** (Coulomb, uniform pressure :math:`p = N/A` over the resting face,
its normal force the weight): a point :math:`r` of the face (from the centre of mass) slides
at :math:`v + \omega\,\hat z\times r`, so the friction and its moment about the vertical are

.. math:: F = -\mu_s p \int_A \hat u\,dA, \quad M = -\mu_s p \int_A (r\times\hat u)_z\,dA,
          \quad \hat u = \frac{v + \omega\hat z\times r}{|v + \omega\hat z\times r|},

integrated by the midpoint rule on a :data:`GRID` x :data:`GRID` grid over the face (the
limit surface of the face, evaluated where the motion is; hand-written: no library gives it).
Where the item does not slide (at the ends) there is none.

**The socks' forces** (in the horizontal plane, each its normal push :math:`\lambda_i` along
the face's normal and a tangential :math:`\tau_i` along the face): the item's Newton-Euler,
:math:`\sum_i (\lambda_i n + \tau_i t) + F = m a` and
:math:`\sum_i (r_i \times (\lambda_i n + \tau_i t))_z + M = I_z \alpha`, three equations in
four unknowns. Their solutions are a line, :math:`x = x_0 + s\,x_1`; the socks can push only,
:math:`\lambda_i \ge 0`, within their cones, :math:`|\tau_i| \le (\mu/\sigma)\lambda_i`: each a
bound on :math:`s`. The least-norm solution on the interval is the push; an empty interval
(the turn needs one sock to pull) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hashi_plan.errors import PlanningError
from hashi_plan.items import Item

#: The face's quadrature: a grid of this many points along each side.
GRID = 48


@dataclass(frozen=True)
class Footprint:
    """The face the item rests on, as quadrature points.

    Attributes:
        points: each point's horizontal position from the centre of mass, world axes, at the
            item's resting yaw ``(P, 2)`` [m].
        weights: each point's share of the face ``(P,)`` (they sum to 1).
    """

    points: NDArray[np.float64]
    weights: NDArray[np.float64]


def footprint(item: Item, yaw: float) -> Footprint:
    """The face ``item`` rests on at ``yaw`` [rad]: a box's bottom rectangle, an upright
    cylinder's disc.

    Raises:
        PlanningError: another shape (it rests on a line or a point, where the pressure is not
            known), ``limit="push turn"``.
    """
    half = item.half_extents
    u = (np.arange(GRID) + 0.5) / GRID * 2.0 - 1.0  # midpoints on [-1, 1]
    a, b = np.meshgrid(u, u, indexing="ij")
    a, b = a.ravel(), b.ravel()
    if item.shape == "box":
        local = np.column_stack([a * half[0], b * half[1]])
        keep = np.ones(len(a), dtype=bool)
    elif item.shape == "cylinder" and item.axis == "z":
        local = np.column_stack([a * half[0], b * half[1]])
        keep = a**2 + b**2 <= 1.0
    else:
        raise PlanningError(
            f"a push that turns the {item.name} needs it resting on a flat face (a box, an "
            f"upright cylinder): a {item.shape} rests on a line or a point",
            limit="push turn",
        )
    c, s = np.cos(yaw), np.sin(yaw)
    points = local[keep] @ np.array([[c, s], [-s, c]])
    return Footprint(points, np.full(len(points), 1.0 / len(points)))


def sliding_friction(
    face: Footprint, velocity: NDArray, omega: float, mu_normal: float, turned: float = 0.0
) -> tuple[NDArray[np.float64], float]:
    """The support's friction on the sliding face ``(2,)`` [N] and its moment about the
    vertical through the centre of mass [N m] (see the module docstring).

    Args:
        face: the resting face, at the item's resting yaw.
        velocity: the centre of mass's horizontal velocity [m/s].
        omega: the item's rate of turn about the vertical [rad/s].
        mu_normal: the support's friction coefficient times its normal force [N].
        turned: how far the item has turned from its resting yaw [rad].
    """
    c, s = np.cos(turned), np.sin(turned)
    r = face.points @ np.array([[c, s], [-s, c]])
    slip = np.asarray(velocity, dtype=float) + omega * np.column_stack([-r[:, 1], r[:, 0]])
    speed = np.linalg.norm(slip, axis=1)
    moving = speed > 1e-12
    direction = np.where(moving[:, None], slip / np.where(moving, speed, 1.0)[:, None], 0.0)
    force = -mu_normal * face.weights[:, None] * direction
    moment = float(np.sum(r[:, 0] * force[:, 1] - r[:, 1] * force[:, 0]))
    return force.sum(axis=0), moment


def sock_forces(
    levers: NDArray, normal: NDArray, needed: NDArray, needed_moment: float, mu: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The socks' normal pushes ``(2,)`` and tangential forces ``(2,)`` [N] that give the item
    the horizontal force ``needed`` ``(2,)`` [N] and the moment ``needed_moment`` [N m] about
    the vertical through its centre of mass: the least-norm one pushing within the cones.

    Args:
        levers: each sock's contact from the centre of mass ``(2, 2)`` [m], horizontal.
        normal: the face's inward normal ``(2,)``, horizontal, unit.
        mu: the socks' friction over its margin.

    Raises:
        PlanningError: no pushing forces within the cones do it (``limit="friction cone"``).
    """
    n = np.asarray(normal, dtype=float)
    t = np.array([-n[1], n[0]])
    cross = lambda r, v: r[0] * v[1] - r[1] * v[0]  # noqa: E731
    # unknowns (lambda0, lambda1, tau0, tau1)
    a = np.array(
        [
            [n[0], n[0], t[0], t[0]],
            [n[1], n[1], t[1], t[1]],
            [cross(levers[0], n), cross(levers[1], n), cross(levers[0], t), cross(levers[1], t)],
        ]
    )
    b = np.array([needed[0], needed[1], needed_moment])
    particular = np.linalg.lstsq(a, b, rcond=None)[0]
    line = np.linalg.svd(a)[2][-1]  # the null space's direction
    # every row g . x >= 0: lambda_i >= 0, mu lambda_i - tau_i >= 0, mu lambda_i + tau_i >= 0
    rows = np.array(
        [[1, 0, 0, 0], [0, 1, 0, 0], [mu, 0, -1, 0], [mu, 0, 1, 0], [0, mu, 0, -1], [0, mu, 0, 1]],
        dtype=float,
    )
    low, high = -np.inf, np.inf
    for g in rows:
        value, rate = g @ particular, g @ line
        if abs(rate) < 1e-15:
            if value < -1e-12:
                low, high = np.inf, -np.inf
            continue
        bound = -value / rate
        low, high = (max(low, bound), high) if rate > 0 else (low, min(high, bound))
    if low > high:
        raise PlanningError(
            "the turn needs a sock to pull: no pushes within the socks' friction cones give "
            f"the item its {needed_moment * 1e3:.2f} mN m about the vertical with its "
            f"{np.linalg.norm(needed) * 1e3:.1f} mN push",
            limit="friction cone",
        )
    s = float(np.clip(0.0, low, high))  # least norm: the particular is orthogonal to the line
    x = particular + s * line
    return x[:2], x[2:]
