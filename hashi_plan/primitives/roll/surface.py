"""Rolling contact geometry of an item's surface: exact for spheres, ellipsoids, cylinders and
capsules (their round side), for NumPy and CasADi alike.

A contact on the item is a point ``u(s)`` of its surface in the item frame, given by surface
coordinates ``s``, with its outward unit normal ``n(s)``:

- ellipsoid and sphere, half axes ``h``: ``s`` a unit 3-vector, ``u = h * s``,
  ``n = (s / h) / |s / h|`` (the gradient of ``sum (u / h)^2``); one equality, ``|s|^2 = 1``;
- cylinder and capsule about axis ``k`` with radius ``rho``: ``s = (phi, z)``, ``u`` at angle
  ``phi`` around the axis and ``z`` along it, ``n`` radial; the contact must stay on the round
  side, ``|z| <= side`` (a capsule's caps and a cylinder's rims are not rolled on).

A box has no rolling contact on a face (the contact would jump to an edge): it is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.items import AXES, Item
from hashi_plan.primitives.core.clearance import ROUND, item_gap

SIDED = ("cylinder", "capsule")


@dataclass(frozen=True)
class RollingSurface:
    """The surface coordinates of one item for rolling contacts.

    Attributes:
        item: the item.
        size: number of surface coordinates (3 for round items, 2 for cylinders and capsules).
        side: half length of a cylinder's or capsule's round side [m] (0 for round items).
    """

    item: Item
    size: int
    side: float

    def point(self, s):
        """``(u, n)``: the surface point [m] and its outward unit normal, item frame."""
        h = np.asarray(self.item.half_extents, dtype=float)
        if self.item.shape in ROUND:
            u = ca.vertcat(*(h[i] * s[i] for i in range(3)))
            grad = ca.vertcat(*(s[i] / h[i] for i in range(3)))
            return u, grad / ca.norm_2(grad)
        k, (a, b), rho = self._axes()
        u, n = [None] * 3, [None] * 3
        u[a], u[b], u[k] = rho * ca.cos(s[0]), rho * ca.sin(s[0]), s[1]
        n[a], n[b], n[k] = ca.cos(s[0]), ca.sin(s[0]), 0.0
        return ca.vertcat(*u), ca.vertcat(*n)

    def equalities(self, s):
        """The rows that must be zero (round items: ``|s|^2 - 1``)."""
        return ca.sumsqr(s) - 1.0 if self.item.shape in ROUND else ca.DM.zeros(0)

    def bounds(self, s):
        """``(rows, lower, upper)`` the coordinates must keep within (the round side)."""
        if self.item.shape in ROUND:
            return ca.DM.zeros(0), [], []
        return s[1], [-self.side], [self.side]

    def coordinates(self, u) -> np.ndarray:
        """Surface coordinates of an item-frame surface point ``u`` (NumPy)."""
        u = np.asarray(u, dtype=float)
        if self.item.shape in ROUND:
            s = u / np.asarray(self.item.half_extents)
            return s / np.linalg.norm(s)
        k, (a, b), _ = self._axes()
        return np.array([np.arctan2(u[b], u[a]), u[k]])

    def clearance(self, point, margin=0.0):
        r"""A function of an item-frame point ``p`` that is 0 or more where the ball of
        radius ``margin`` [m] about it is clear of the item, for clearance rows (``>= 0``):
        :math:`(d(p) - m) / \min h`, in the item's smallest half axes, with :math:`d` the
        item's signed distance of :func:`~hashi_plan.primitives.core.clearance.item_gap` (exact for
        cylinders and capsules, a lower bound for round items). ``margin`` may be a CasADi
        expression (a shaft's radius less the dent and the rod's bending, which depend on the
        contact force).

        Exact distances replaced a superquadric of the bounding cylinder, which rounded the
        rims (a shaft could pass a few millimetres over a rim's edge); they also solve in
        fewer iterations (the cooked scallop's 90 and 135 degrees about z: 10 and 11, not 12
        and 15). A point beyond either end is clear whatever its distance from the axis (an
        endless cylinder limited the cooked scallop's roll about z to 101 degrees, at a shaft
        point 1.4 mm above its top).
        """
        h = np.asarray(self.item.half_extents, dtype=float)
        return (item_gap(self.item, point) - margin) / float(np.min(h))

    def _axes(self):
        k = AXES.index(self.item.axis)
        a, b = [i for i in range(3) if i != k]
        return k, (a, b), float(self.item.half_extents[a])


def rolling_surface(item: Item, axis_in_item: np.ndarray) -> RollingSurface:
    """The rolling surface of ``item`` for a roll about ``axis_in_item`` (unit, item frame).

    Raises:
        PlanningError: the shape cannot roll about that axis (a box; a cylinder or capsule not
            about its own axis), naming what can.
    """
    if item.shape in ROUND:
        return RollingSurface(item, 3, 0.0)
    if item.shape in SIDED:
        k = AXES.index(item.axis)
        if abs(abs(axis_in_item[k]) - 1.0) > 1e-6:
            raise PlanningError(
                f"{item.name} is a {item.shape}: it rolls only about its own {item.axis} axis, "
                f"not about {np.round(axis_in_item, 3).tolist()} in its frame; valid: the roll "
                "axis along the item's axis",
                limit="rolling contact model",
            )
        h = np.asarray(item.half_extents)
        radius = float(h[(k + 1) % 3])
        side = float(h[k] - (radius if item.shape == "capsule" else 0.0))
        # keep the sock's contact patch (a few mm) off the rim: 80 % of the side
        return RollingSurface(item, 2, 0.8 * side)
    raise PlanningError(
        f"{item.name} is a {item.shape}: a flat face has no rolling contact (the contact would "
        f"jump to an edge); rolling works for {ROUND + SIDED}",
        limit="rolling contact model",
    )
