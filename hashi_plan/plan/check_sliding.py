"""The re-check of an item sliding on the support: its friction from the plan file alone.

Translating, the support's friction is the sliding one against the item's velocity,
:math:`-\\mu_s N \\hat v`. Turning too (a push with both socks), it is the integral over the
face it rests on of the friction at each point's own slip, uniform pressure :math:`N/A`:

.. math:: F = -\\frac{\\mu_s N}{A}\\int_A \\hat u\\,dA, \\quad
          M_z = -\\frac{\\mu_s N}{A}\\int_A (r \\times \\hat u)_z\\,dA, \\quad
          \\hat u \\parallel v + \\omega \\hat z \\times r,

here by Gauss-Legendre quadrature (:data:`ORDER` points a side; the planner integrates by the
midpoint rule on its own grid), on the face of a box or an upright cylinder, turned as the
file's orientation says. The file's moment about the vertical through the centre of mass is
its support force's at its support point and its support torque.
"""

from __future__ import annotations

import numpy as np

from hashi_plan.plan.findings import Check, CheckContext, Findings, rotations
from hashi_plan.plan.phases import phase_mask
from hashi_plan.plan.schema import Plan

#: Gauss-Legendre points along each side of the face (a disc: along its radius and around).
ORDER = 32
#: How far the file's friction may lie from the integral, over the sliding friction [1]: the
#: planner's midpoint rule and this quadrature differ by less near a point where the face
#: does not slip.
RELATIVE_TOL = 2e-3


def check_sliding(plan: Plan, ctx: CheckContext, found: Findings) -> None:
    """Where the item slides, the support's friction force and moment the face integral's."""
    fs = plan.support_force
    sliding = phase_mask(plan.phases, "sliding")
    v = plan.object_velocity[:, :2]
    omega = plan.object_angular_velocity[:, 2]
    moving = sliding & ((np.linalg.norm(v, axis=1) > 1e-9) | (np.abs(omega) > 1e-9))
    mu_s = ctx.item["support_friction"]
    force_off, moment_off = np.zeros(len(plan.t)), np.zeros(len(plan.t))
    face = _face(ctx.item) if np.any(np.abs(omega[moving]) > 1e-12) else None
    lever = plan.support_points - plan.object_position
    moment = lever[:, 0] * fs[:, 1] - lever[:, 1] * fs[:, 0] + plan.support_torques[:, 2]
    for k in np.flatnonzero(moving):
        scale = mu_s * fs[k, 2]
        if abs(omega[k]) <= 1e-12:  # translating: every point slides along v
            f, m = -scale * v[k] / np.linalg.norm(v[k]), 0.0
        else:
            points, weights = face
            r = points @ rotations(plan.object_quaternion[k : k + 1])[0][:2, :2].T
            slip = v[k] + omega[k] * np.column_stack([-r[:, 1], r[:, 0]])
            unit = slip / np.maximum(np.linalg.norm(slip, axis=1), 1e-15)[:, None]
            f = -scale * (weights[:, None] * unit).sum(axis=0)
            m = -scale * np.sum(weights * (r[:, 0] * unit[:, 1] - r[:, 1] * unit[:, 0]))
        force_off[k] = np.linalg.norm(fs[k, :2] - f) / scale
        moment_off[k] = abs(moment[k] - m) / (scale * _reach(ctx.item))
    found.report(Check.SLIDING_FRICTION, force_off, RELATIVE_TOL)
    found.report(Check.SLIDING_FRICTION_MOMENT, moment_off, RELATIVE_TOL)


def _face(item: dict) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature points of the resting face in the item's frame ``(P, 2)`` [m] and their
    weights ``(P,)`` (summing to 1): a box's rectangle, else the disc of its half width (the
    planner turns boxes and upright cylinders only)."""
    half = 0.5 * np.asarray(item["dimensions"], dtype=float)
    nodes, w = np.polynomial.legendre.leggauss(ORDER)
    if item["shape"] == "box":
        a, b = np.meshgrid(nodes, nodes, indexing="ij")
        points = np.column_stack([a.ravel() * half[0], b.ravel() * half[1]])
        weights = np.outer(w, w).ravel() / 4.0
        return points, weights
    # an upright cylinder: r on [0, R] (weight r), the angle on [0, 2 pi)
    radius = half[0]
    rho = 0.5 * (nodes + 1.0) * radius
    theta = np.arange(2 * ORDER) * np.pi / ORDER
    rr, tt = np.meshgrid(rho, theta, indexing="ij")
    points = np.column_stack([(rr * np.cos(tt)).ravel(), (rr * np.sin(tt)).ravel()])
    weights = np.outer(w * rho, np.ones(2 * ORDER)).ravel()
    return points, weights / weights.sum()


def _reach(item: dict) -> float:
    """The face's half diagonal (a moment's scale) [m]."""
    half = 0.5 * np.asarray(item["dimensions"], dtype=float)
    return float(np.hypot(half[0], half[1]))
