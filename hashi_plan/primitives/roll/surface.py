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

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.items import AXES, Item
from hashi_plan.primitives.core.clearance import ROUND, item_gap

SIDED = ("cylinder", "capsule")


@dataclass(frozen=True)
class RollingSurface:
    """The surface coordinates of one item's shape for rolling contacts.

    Attributes:
        shape: the item's shape (:data:`~hashi_plan.items.SHAPES`).
        axis: the item's own axis (a cylinder's or capsule's), ``"x"``, ``"y"`` or ``"z"``.
        half_extents: the item's half extents [m]: numbers, or a built problem's parameters
            (a CasADi column), when the same rows serve every item of the shape
            (:meth:`parametrised`).
        size: number of surface coordinates (3 for round items, 2 for cylinders and capsules).
        side: half length of a cylinder's or capsule's round side the contacts keep to [m]
            (0 for round items); a number or a parameter, as ``half_extents``.
    """

    shape: str
    axis: str
    half_extents: object
    size: int
    side: object

    def parametrised(self, half_extents, side) -> RollingSurface:
        """The same shape with symbolic ``half_extents`` (3) and ``side`` (CasADi)."""
        return replace(self, half_extents=half_extents, side=side)

    def point(self, s):
        """``(u, n)``: the surface point [m] and its outward unit normal, item frame."""
        h = self.half_extents
        if self.shape in ROUND:
            u = ca.vertcat(*(h[i] * s[i] for i in range(3)))
            grad = ca.vertcat(*(s[i] / h[i] for i in range(3)))
            return u, grad / ca.norm_2(grad)
        k, (a, b), rho = self._axes()
        u, n = [None] * 3, [None] * 3
        u[a], u[b], u[k] = rho * ca.cos(s[0]), rho * ca.sin(s[0]), s[1]
        n[a], n[b], n[k] = ca.cos(s[0]), ca.sin(s[0]), 0.0
        return ca.vertcat(*u), ca.vertcat(*n)

    def points(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`point`'s NumPy twin for many coordinates at once (numeric half extents):
        ``s`` (..., size) to the surface points and outward unit normals (..., 3) [m]."""
        s = np.asarray(s, dtype=float)
        h = np.asarray(self.half_extents, dtype=float)
        if self.shape in ROUND:
            grad = s / h
            return h * s, grad / np.linalg.norm(grad, axis=-1, keepdims=True)
        k, (a, b), rho = self._axes()
        u, n = np.zeros((*s.shape[:-1], 3)), np.zeros((*s.shape[:-1], 3))
        u[..., a], u[..., b], u[..., k] = (
            rho * np.cos(s[..., 0]),
            rho * np.sin(s[..., 0]),
            s[..., 1],
        )
        n[..., a], n[..., b] = np.cos(s[..., 0]), np.sin(s[..., 0])
        return u, n

    def equalities(self, s):
        """The rows that must be zero (round items: ``|s|^2 - 1``)."""
        return ca.sumsqr(s) - 1.0 if self.shape in ROUND else ca.DM.zeros(0)

    def bounds(self, s):
        """``(rows, lower, upper)`` the coordinates must keep within (the round side)."""
        if self.shape in ROUND:
            return ca.DM.zeros(0), [], []
        return s[1], [-self.side], [self.side]

    def coordinates(self, u) -> np.ndarray:
        """Surface coordinates of an item-frame surface point ``u`` (NumPy; numeric half
        extents only)."""
        u = np.asarray(u, dtype=float)
        if self.shape in ROUND:
            s = u / np.asarray(self.half_extents, dtype=float)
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
        h = self.half_extents
        smallest = ca.mmin(h) if isinstance(h, ca.MX | ca.SX) else float(np.min(h))
        return (item_gap(self, point) - margin) / smallest

    def _axes(self):
        k = AXES.index(self.axis)
        a, b = [i for i in range(3) if i != k]
        return k, (a, b), self.half_extents[a]


def rolling_surface(item: Item, axis_in_item: np.ndarray) -> RollingSurface:
    """The rolling surface of ``item`` for a roll about ``axis_in_item`` (unit, item frame).

    Raises:
        PlanningError: the shape cannot roll about that axis (a box; a cylinder or capsule not
            about its own axis), naming what can.
    """
    h = np.asarray(item.half_extents, dtype=float)
    if item.shape in ROUND:
        return RollingSurface(item.shape, item.axis, h, 3, 0.0)
    if item.shape in SIDED:
        k = AXES.index(item.axis)
        if abs(abs(axis_in_item[k]) - 1.0) > 1e-6:
            raise PlanningError(
                f"{item.name} is a {item.shape}: it rolls only about its own {item.axis} axis, "
                f"not about {np.round(axis_in_item, 3).tolist()} in its frame; valid: the roll "
                "axis along the item's axis",
                limit="rolling contact model",
            )
        radius = float(h[(k + 1) % 3])
        side = float(h[k] - (radius if item.shape == "capsule" else 0.0))
        # keep the sock's contact patch (a few mm) off the rim: 80 % of the side
        return RollingSurface(item.shape, item.axis, h, 2, 0.8 * side)
    raise PlanningError(
        f"{item.name} is a {item.shape}: a flat face has no rolling contact (the contact would "
        f"jump to an edge); rolling works for {ROUND + SIDED}",
        limit="rolling contact model",
    )
