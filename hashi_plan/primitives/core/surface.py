"""An item's surface for many rays at once: the vectorised twins of
:meth:`Item.surface_point <hashi_plan.items.Item.surface_point>`,
:meth:`~hashi_plan.items.Item.normal_at` and :meth:`~hashi_plan.items.Item.support`.

The feasibility query over many candidates (:mod:`hashi_plan.primitives.grasp.feasibility_many`)
places thousands of grasp lines at once; the planner keeps the one-point methods, whose
numbers its plans are made of. Each function here takes points or directions ``(N, 3)`` and
computes, row by row, what its twin computes for one (``tests/test_feasibility_many.py``
holds them equal on every shape).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hashi_plan.items import AXES, Item

FloatArray = NDArray[np.float64]


def surface_exits(item: Item, directions: FloatArray, origin: FloatArray) -> FloatArray:
    """Where the rays from ``origin`` (3,) along unit ``directions`` ``(N, 3)`` leave the item
    [m] (item frame): the same bisection on :meth:`~hashi_plan.items.Item.contains` as
    :meth:`~hashi_plan.items.Item.surface_point`, every ray at once, until none has a float
    left between its bounds."""
    n = len(directions)
    inside = np.zeros(n)
    outside = np.full(n, float(np.linalg.norm(item.dimensions) + np.linalg.norm(origin)))
    for _ in range(200):
        middle = 0.5 * (inside + outside)
        if np.all((middle == inside) | (middle == outside)):
            break
        # a converged ray's middle is one of its bounds, which the update leaves as it is
        hit = item.contains(origin + middle[:, None] * directions)
        inside, outside = np.where(hit, middle, inside), np.where(hit, outside, middle)
    return origin + inside[:, None] * directions


def normals(item: Item, points: FloatArray) -> FloatArray:
    """Outward unit normals of the surface at item-frame ``points`` ``(N, 3)``."""
    p = np.asarray(points, dtype=float)
    h = item.half_extents
    out = np.zeros_like(p)
    rows = np.arange(len(p))
    if item.shape == "box":
        face = np.argmax(np.abs(p) / h, axis=1)
        out[rows, face] = np.where(p[rows, face] >= 0, 1.0, -1.0)
        return out
    if item.shape in ("ellipsoid", "sphere"):
        normal = p / h**2
        return normal / np.linalg.norm(normal, axis=1, keepdims=True)
    k = AXES.index(item.axis)
    radial = [i for i in range(3) if i != k]
    radius = h[radial[0]]
    if item.shape == "cylinder":
        rho = np.hypot(p[:, radial[0]], p[:, radial[1]])
        cap = np.abs(p[:, k]) / h[k] >= rho / radius
        with np.errstate(invalid="ignore", divide="ignore"):
            side = p[:, radial] / rho[:, None]
        out[:, radial] = np.where(cap[:, None], 0.0, side)
        out[:, k] = np.where(cap, np.where(p[:, k] >= 0, 1.0, -1.0), 0.0)
        return out
    half_body = h[k] - radius
    centre = np.zeros_like(p)
    centre[:, k] = np.clip(p[:, k], -half_body, half_body)
    normal = p - centre
    return normal / np.linalg.norm(normal, axis=1, keepdims=True)


def supports(item: Item, directions: FloatArray) -> FloatArray:
    """Support function of the item for item-frame ``directions`` ``(N, 3)`` [m]: the largest
    ``w . p`` over its points for each unit ``w``."""
    w = np.asarray(directions, dtype=float)
    w = w / np.linalg.norm(w, axis=1, keepdims=True)
    h = item.half_extents
    if item.shape == "box":
        return np.sum(h * np.abs(w), axis=1)
    if item.shape in ("ellipsoid", "sphere"):
        return np.sqrt(np.sum((h * w) ** 2, axis=1))
    k = AXES.index(item.axis)
    radius = h[(k + 1) % 3]
    half_body = h[k] - (radius if item.shape == "capsule" else 0.0)
    if item.shape == "cylinder":
        across = np.sqrt(np.maximum(0.0, 1.0 - w[:, k] ** 2))
        return half_body * np.abs(w[:, k]) + radius * across
    return half_body * np.abs(w[:, k]) + radius
