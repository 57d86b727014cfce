"""How far a point lies outside an item, for the rows that keep the sticks' shafts clear of it
(CasADi, item frame, metres).

- :func:`item_gap`: the signed distance of a box, a cylinder or a capsule, exact, and a lower
  bound of it for a sphere or an ellipsoid, for the flip's shaft rows and, through
  :meth:`hashi_plan.primitives.roll.surface.RollingSurface.clearance`, the roll's;
- :func:`ellipsoid_gap`: that bound;
- :func:`shaft_allowance`: how much of a shaft's radius the item's dent and the rod's bending
  take up.

Their NumPy twin, exact for every shape, is :func:`hashi_plan.items.signed_distance` (the plan
checker's).

Written by hand: CasADi has no distance functions for shapes, and Pinocchio's (HPP-FCL) are
not CasADi expressions.
"""

from __future__ import annotations

from typing import Protocol

import casadi as ca
import numpy as np

from hashi_plan.items import AXES

ROUND = ("sphere", "ellipsoid")
_TINY = 1e-6  # [m]


def ellipsoid_gap(point, half_axes: np.ndarray):
    r"""A lower bound of the distance [m] from ``point`` to the ellipsoid of ``half_axes``
    (centred at the origin, :math:`D = \mathrm{diag}(h)`), negative inside:

    .. math:: \sigma(p) = \frac{(|D^{-1} p| - 1)\,|D^{-1} p|}{|D^{-2} p|},

    the gap between ``p`` and the ellipsoid along the normal :math:`n \propto D^{-2} p` of the
    scaled ellipsoid through ``p``: :math:`n \cdot p` less the ellipsoid's support
    :math:`|D n|` in that direction. That plane separates ``p`` from the ellipsoid, so the
    distance is at least :math:`\sigma`; exact for a sphere, and to first order in the gap off
    any surface point (the medium shrimp's, 2 mm off its rim, reads 15 % short).
    """
    h = _column(half_axes)
    scaled = ca.norm_2(point / h)
    return (scaled - 1.0) * scaled / ca.norm_2(point / (h * h))


class Shaped(Protocol):
    """What :func:`item_gap` reads of an item: an :class:`~hashi_plan.items.Item`, or a rolling
    surface (:class:`~hashi_plan.primitives.roll.surface.RollingSurface`)."""

    shape: str
    axis: str
    half_extents: object


def item_gap(item: Shaped, point, half_extents=None):
    """How far the item-frame ``point`` lies outside ``item`` [m], negative inside: the exact
    signed distance of a box, a cylinder (both from the excess of the point's coordinates over
    the half extents, the cylinder's radially and along its axis) and a capsule (the distance
    to its axis segment less its radius), each C1 outside the item as every convex set's
    distance is; for a sphere or an ellipsoid, the separating-plane lower bound
    :func:`ellipsoid_gap`. The tangent plane of the contact alone would be exact only beside a
    flat face: the potsticker's cap curves 8 mm away from it at 14 mm above the contact, and
    a sashimi slice's end face stops 2.5 mm above it.

    ``half_extents`` [m], if given, stand in for the item's own: a CasADi column (a built
    problem's parameters) or numbers; the item then gives its shape and axis only."""
    h = _column(item.half_extents if half_extents is None else half_extents)
    if item.shape in ROUND:
        return ellipsoid_gap(point, h)
    if item.shape == "box":
        excess = ca.fabs(point) - h
    else:
        k = AXES.index(item.axis)
        a, b = [j for j in range(3) if j != k]
        rho = h[a]
        if item.shape == "capsule":
            on_axis = ca.fmin(ca.fmax(point[k], rho - h[k]), h[k] - rho)
            return _length(point - on_axis * ca.DM(np.eye(3)[k])) - rho
        radial = _length(ca.vertcat(point[a], point[b]))
        excess = ca.vertcat(radial - rho, ca.fabs(point[k]) - h[k])
    return _length(ca.fmax(excess, 0.0)) + ca.fmin(ca.mmax(excess), 0.0)


def shaft_allowance(normal_force, contact_stiffness: float, rod_stiffness: float, profile: float):
    """How much closer to the item than its radius a shaft point may come [m], as the grasp
    allows (:mod:`hashi_plan.primitives.grasp.knot`): the item's dent under the contact's
    ``normal_force`` [N], ``n / k_item``, and the rod's bending back from the commanded rod,
    its tip deflection ``n / k_rod`` times the cantilever ``profile`` at that point
    (:func:`hashi_plan.robot.geometry.rod_bend_profile`)."""
    return normal_force / contact_stiffness + normal_force / rod_stiffness * profile


def _column(values):
    """Half extents as a CasADi column: a symbolic one as it is, numbers as a ``DM``."""
    if isinstance(values, ca.MX | ca.SX):
        return values
    return ca.DM(np.asarray(values, dtype=float).ravel())


def _length(vector):
    """``|vector|`` [m], up to 1 um short (so a gap made of it, up to 2 um short, errs to the
    safe side), with a finite derivative at zero (a point on a face's plane, or on an axis),
    where the norm's is 0/0."""
    return ca.sqrt(ca.sumsqr(vector) + _TINY**2) - _TINY
