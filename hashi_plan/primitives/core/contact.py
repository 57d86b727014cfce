"""Friction at a point contact: the polyhedral cone every primitive holds its forces in."""

from __future__ import annotations

import casadi as ca
import numpy as np

#: Faces of the friction pyramid.
PYRAMID_FACES = 8


def friction_pyramid() -> ca.DM:
    """The polyhedral friction cone's face normals ``(8, 2)``: the regular 8-sided pyramid
    inscribed in the circular cone, ``|t . d_j| <= mu cos(pi/8) n`` written as
    ``(d_j / cos(pi/8)) . t <= mu n``. Linear, so it has no degenerate apex at ``n = 0``
    (unlike the squared second-order cone), and conservative by at most
    ``1 - cos(pi/8) = 7.6 %``."""
    angles = np.arange(PYRAMID_FACES) * 2 * np.pi / PYRAMID_FACES
    return ca.DM(np.column_stack([np.cos(angles), np.sin(angles)]) / np.cos(np.pi / PYRAMID_FACES))
