"""The shaft rows' distances (hashi_plan/primitives/core/clearance.py) against independent truths:
the item's support function and its surface found by bisection (items.py), and the exact
point-to-ellipsoid distance."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import minimize

from hashi_plan.items import load_item
from hashi_plan.primitives.core.clearance import ellipsoid_gap, item_gap

_POINT = ca.SX.sym("p", 3)


def _gap_function(item):
    return ca.Function("gap", [_POINT], [item_gap(item, _POINT)])


def _unit(rng, count):
    d = rng.normal(size=(count, 3))
    return d / np.linalg.norm(d, axis=1)[:, None]


def _dual_distance(item, point, directions, support) -> float:
    """The distance of an outside point from a convex item as the largest ``u . p - h(u)``
    over unit directions ``u`` (``h`` the item's support function): the best of the sampled
    directions, refined by Nelder-Mead over the direction's angles."""
    best = directions[np.argmax(directions @ point - support)]

    def negative(angles):
        u = np.array(
            [np.cos(angles[0]) * np.cos(angles[1]), np.sin(angles[0]) * np.cos(angles[1]), 0.0]
        )
        u[2] = np.sin(angles[1])
        return -(u @ point - item.support(u))

    start = [np.arctan2(best[1], best[0]), np.arcsin(np.clip(best[2], -1.0, 1.0))]
    found = minimize(
        negative, start, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14}
    )
    return -float(found.fun)


@pytest.mark.parametrize("name", ["silicone_0040", "cooked_scallop", "sushi_roll", "potsticker"])
def test_the_gap_of_a_box_cylinder_or_capsule_is_its_distance(name):
    """At seeded points around the item, the gap is the distance computed from the item's
    support function (items.py) alone (:func:`_dual_distance`), to the 2 um the gap's smoothed
    norms may read short; it is no more than the distance to the nearest of 4 000 surface
    points found by bisection on ``contains``; inside, it is negative."""
    item = load_item(name)
    gap = _gap_function(item)
    rng = np.random.default_rng(3)
    h = np.asarray(item.half_extents)
    directions = _unit(rng, 4000)
    support = np.array([item.support(u) for u in directions])
    surface = np.array([item.surface_point(u)[0] for u in directions])
    points = rng.uniform(-1.6, 1.6, size=(400, 3)) * h
    inside = item.contains(points)
    assert inside.any() and (~inside).any()
    for p in points[~inside][:40]:
        value = float(gap(p))
        assert value == pytest.approx(_dual_distance(item, p, directions, support), abs=2e-6)
        assert value <= float(np.min(np.linalg.norm(surface - p, axis=1))) + 1e-9
    assert all(float(gap(p)) < 0.0 for p in points[inside])


@pytest.mark.parametrize("name", ["silicone_0040", "cooked_scallop", "potsticker"])
def test_the_gap_has_finite_derivatives_on_faces_and_axes(name):
    """Points on a face's plane and on the item's axis, where a norm's derivative is 0/0: the
    gap's gradient there is finite, and matches central differences off the kinks."""
    item = load_item(name)
    h = np.asarray(item.half_extents)
    gradient = ca.Function("g", [_POINT], [ca.gradient(item_gap(item, _POINT), _POINT)])
    gap = _gap_function(item)
    for p in (np.array([0.0, 0.0, 2 * h[2]]), np.array([2 * h[0], 0.0, 0.0]), np.zeros(3)):
        assert np.all(np.isfinite(np.asarray(gradient(p))))
    p = 1.3 * h * np.array([0.9, 0.4, 1.1])  # outside, off every kink
    step = 1e-7
    numeric = [
        (float(gap(p + step * e)) - float(gap(p - step * e))) / (2 * step) for e in np.eye(3)
    ]
    np.testing.assert_allclose(np.asarray(gradient(p)).ravel(), numeric, atol=1e-6)


@pytest.mark.parametrize("name", ["grape", "shrimp_medium", "edamame"])
def test_the_round_gap_is_a_lower_bound_of_the_distance(name):
    """``ellipsoid_gap`` against the exact point-to-ellipsoid distance (``Item.distance``,
    itself tested below), at seeded points
    outside the item: it never exceeds the distance, is the distance to first order along
    each surface point's normal, is negative inside, and is a sphere's distance exactly."""
    item = load_item(name)
    h = np.asarray(item.half_extents)
    gap = ca.Function("gap", [_POINT], [ellipsoid_gap(_POINT, h)])
    rng = np.random.default_rng(17)
    for d in _unit(rng, 400):
        u = h * d / np.linalg.norm(d)  # a surface point
        normal = item.normal_at(u)
        for offset in (1e-4, 2e-3, 8e-3):
            along = u + offset * normal  # its nearest surface point is u, at the offset
            assert 0.0 < float(gap(along)) <= offset * (1 + 1e-9)
        assert float(gap(u + 1e-6 * normal)) == pytest.approx(1e-6, rel=2e-3)
        off = u * rng.uniform(1.01, 1.6)  # outside, not along a normal
        assert 0.0 < float(gap(off)) <= item.distance(off) * (1 + 1e-9)
    inside = h * _unit(rng, 50) * rng.uniform(0.0, 0.99, size=(50, 1))
    assert all(float(gap(p)) < 0.0 for p in inside)
    sphere = replace(item, shape="sphere", dimensions=(0.02,) * 3)
    sphere_gap = _gap_function(sphere)
    for p in rng.uniform(-0.05, 0.05, size=(50, 3)):
        assert float(sphere_gap(p)) == pytest.approx(np.linalg.norm(p) - 0.01, abs=1e-15)


def _surface_distance(half_axes: np.ndarray, point: np.ndarray, rng) -> float:
    """The distance from ``point`` to the ellipsoid's surface by brute force: the least
    ``|p - h * s(angles)|`` over the surface's angles, Nelder-Mead from 40 seeded starts."""

    def distance(angles):
        s = np.array(
            [
                np.cos(angles[0]) * np.cos(angles[1]),
                np.sin(angles[0]) * np.cos(angles[1]),
                np.sin(angles[1]),
            ]
        )
        return float(np.linalg.norm(point - half_axes * s))

    starts = rng.uniform([-np.pi, -np.pi / 2], [np.pi, np.pi / 2], size=(40, 2))
    options = {"xatol": 1e-12, "fatol": 1e-15}
    return min(minimize(distance, x0, method="Nelder-Mead", options=options).fun for x0 in starts)


@pytest.mark.parametrize("name", ["grape", "shrimp_medium"])
def test_item_distance_of_an_ellipsoid_is_the_distance_to_its_surface(name):
    """``Item.distance`` (the plan checker's) against a brute-force search over the surface,
    at seeded points inside and outside: equal in size, negative inside."""
    item = load_item(name)
    h = np.asarray(item.half_extents)
    rng = np.random.default_rng(23)
    for p in rng.uniform(-1.5, 1.5, size=(12, 3)) * h:
        truth = _surface_distance(h, p, rng)
        sign = 1.0 if not item.contains(p) else -1.0
        assert item.distance(p) == pytest.approx(sign * truth, abs=1e-9)


@pytest.mark.parametrize("name", ["silicone_0040", "cooked_scallop", "sushi_roll", "potsticker"])
def test_item_distance_is_the_twin_of_the_rows_gap(name):
    """``Item.distance`` (NumPy, the plan checker's) and ``item_gap`` (CasADi, the rows') agree
    at seeded points inside and outside, to the 2 um the rows' smoothed norms read short."""
    item = load_item(name)
    gap = _gap_function(item)
    rng = np.random.default_rng(29)
    for p in rng.uniform(-1.5, 1.5, size=(200, 3)) * np.asarray(item.half_extents):
        assert float(gap(p)) == pytest.approx(item.distance(p), abs=2e-6)


@pytest.mark.parametrize("name", ["grape", "cooked_scallop", "salmon_sashimi", "edamame"])
def test_half_extents_as_parameters_give_the_items_own_gap(name):
    """A kept roll problem passes the half extents as parameters (one set of rows for every
    item of a shape): with another item's size in the item and this item's as the
    parameters, the gap is this item's own, at random points in and around it."""
    item = load_item(name)
    other = replace(item, dimensions=tuple(1.7 * d for d in item.dimensions))
    h = ca.SX.sym("h", 3)
    parametric = ca.Function("gap", [_POINT, h], [item_gap(other, _POINT, half_extents=h)])
    own = _gap_function(item)
    rng = np.random.default_rng(11)
    for point in rng.normal(scale=2.0 * max(item.half_extents), size=(50, 3)):
        assert float(parametric(point, item.half_extents)) == pytest.approx(
            float(own(point)), abs=1e-15
        )
