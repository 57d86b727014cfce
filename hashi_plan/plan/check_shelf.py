r"""The re-check of a shelf from the plan file (``limits["shelf"]``): the lift's lower stick
carries the item on its shaft, the contact ``s`` up the rod from the tip.

- **Where the contact is.** On the rod's cylinder there: the commanded tip less ``s`` along
  the rod (the sensor frame's z, which runs along it), plus the rod's radius along the
  normal, bent back by the rod's deflection at that point. The rod is a cantilever clamped in
  the sensor, so its stiffness ``s`` up from the tip is the tip's times
  :math:`(L / (L - s))^3`, ``L = l_c + h_{ft}``.
- **A line contact.** The rod lies along the item's face, :math:`|u \cdot n| \le` 1e-6 while
  touching.
- **Clear of the item.** At every knot the sock keeps out of the item
  (signed distance at least its radius), and the rod's axis from the tip to the item's near
  side at least the rod's radius, less the item's dent and the rod's bending at the contact
  while it carries it. (A loaded rod curves, so its points off the contact come nearer the
  face than the bending at the contact says, by at most :math:`1.5\,\delta\,d / (L - s)` at
  a distance ``d`` from it: 0.05 mm under the tuna nigiri, against a 1.3 mm dent.)
"""

from __future__ import annotations

import numpy as np

from hashi_plan.items import signed_distance
from hashi_plan.plan.findings import TOL, Check, CheckContext, Findings, rotations
from hashi_plan.plan.schema import Plan

#: How many points of the rod the clearance checks, from the tip to the item's near side.
SHELF_POINTS = 9
#: How far from parallel to the face a line contact's rod may be (``|u . n|``).
PARALLEL_TOL = 1e-6


def shelf_stick(plan: Plan) -> int | None:
    """The stick that carries the item on its shaft, or ``None``."""
    shelf = plan.limits.get("shelf")
    return None if shelf is None else int(shelf["stick"])


def shaft_stiffness(geometry: dict, along: float) -> float:
    """The rod's stiffness under a load ``along`` [m] up from its tip [N/m], from a plan's
    geometry record: the tip's, :math:`k_{tip} (L / (L - s))^3` (a cantilever clamped in the
    sensor, ``L = l_c + h_ft``)."""
    length = geometry["l_c"] + geometry["ft_sensor_offset"]
    return geometry["tip_stiffness"] * (length / (length - along)) ** 3


def contact_on_rod(
    plan: Plan, ctx: CheckContext, index: int, fn: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Where stick ``index``'s contact lies on it, the rod undeflected ``(K, 3)`` [m], world:
    on the sock, or on a shelf's shaft; and the rod's bending there under ``fn`` ``(K,)``
    [m]."""
    stick, geo = plan.sticks[index], ctx.geo
    n = stick.contact_normal
    if shelf_stick(plan) != index:
        return stick.tip + geo["sock_radius"] * n, fn / geo["tip_stiffness"]
    along = float(plan.limits["shelf"]["along"])
    axis = rotations(stick.sensor_quaternion)[:, :, 2]
    return stick.tip - along * axis + geo["stick_radius"] * n, fn / shaft_stiffness(geo, along)


def check_shelf(plan: Plan, ctx: CheckContext, found: Findings, index: int, fn) -> None:
    """A shelf along the item's face and clear of it (see the module docstring)."""
    stick, item, geo = plan.sticks[index], ctx.item, ctx.geo
    axis = rotations(stick.sensor_quaternion)[:, :, 2]
    active = stick.contact_active
    tilt = np.abs(np.einsum("ki,ki->k", axis, stick.contact_normal))
    found.report(Check.SHELF_PARALLEL, np.where(active, tilt, 0.0), PARALLEL_TOL, index)
    _, bend = contact_on_rod(plan, ctx, index, fn)
    allowance = np.where(active, fn / item["contact_stiffness"] + bend, 0.0)
    half_extents = 0.5 * np.asarray(item["dimensions"], dtype=float)
    near = float(plan.limits["shelf"]["near"])
    for height in np.linspace(0.0, near, SHELF_POINTS):
        point = stick.tip - height * axis - plan.object_position
        point_item = np.einsum("kji,kj->ki", ctx.r_wi, point)
        gap = signed_distance(item["shape"], half_extents, item.get("axis", "z"), point_item)
        radius = geo["sock_radius"] if height == 0.0 else geo["stick_radius"]
        excess = radius - (0.0 if height == 0.0 else allowance) - gap
        detail = f"{height * 1e3:.1f} mm above the tip"
        found.report(Check.SHELF_CLEARANCE, excess, TOL["position"], index, detail)
