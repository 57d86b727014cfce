"""The re-check of a container's or a rack's clearances from the plan file
(``limits.container``, ``limits.rack``), by their NumPy forms
(:func:`~hashi_plan.container.wall_margins`, :func:`~hashi_plan.rack.rack_margins`)."""

from __future__ import annotations

import numpy as np

from hashi_plan.container import Container, wall_margins
from hashi_plan.plan.findings import Check, CheckContext, Findings, rotations
from hashi_plan.plan.schema import Plan
from hashi_plan.rack import Rack, rack_margins


def check_container(plan: Plan, ctx: CheckContext, found: Findings, index: int) -> None:
    """A container's walls and rim kept clear (``limits.container``), until the transport:
    the sock and the rod where it crosses the rim's plane inside the walls by the margin, the
    pivot over the rim by it (:func:`~hashi_plan.container.wall_margins`)."""
    record = ctx.lim.get("container")
    if record is None:
        return
    box = Container.from_record(record)
    over = np.array([phase != "transport" for phase in plan.phases])
    stick = plan.sticks[index]
    margins = wall_margins(
        box,
        stick.tip[over],
        rotations(stick.sensor_quaternion)[over][:, :, 2],
        rim=box.rim(ctx.lim["support_height"]),
        sock_radius=ctx.geo["sock_radius"],
        stick_radius=ctx.geo["stick_radius"],
        stick_length=ctx.geo["l_c"],
    )
    knots = np.flatnonzero(over)
    for part in ("sock", "rod"):
        excess = np.full((len(plan.t), 2), -np.inf)
        excess[knots] = -margins[part]
        found.report(Check.CONTAINER_WALL, excess, 1e-9, index, part)
    excess = np.full(len(plan.t), -np.inf)
    excess[knots] = -margins["pivot"]
    found.report(Check.CONTAINER_RIM, excess, 1e-9, index, "pivot")


def check_rack(plan: Plan, ctx: CheckContext, found: Findings, index: int) -> None:
    """A rack's rails and floor kept clear (``limits.rack``), until the transport: the sock at
    the tip and the rod at the pivot inside the slot, both over the floor, by the margin
    (:func:`~hashi_plan.rack.rack_margins`). The pivot is ``ft_sensor_offset`` below the
    sensor's origin along the rod."""
    record = ctx.lim.get("rack")
    if record is None:
        return
    over = np.array([phase != "transport" for phase in plan.phases])
    stick = plan.sticks[index]
    axis = rotations(stick.sensor_quaternion)[:, :, 2]
    margins = rack_margins(
        Rack.from_record(record),
        stick.tip,
        stick.sensor_origin + ctx.geo["ft_sensor_offset"] * axis,
        support_height=ctx.lim["support_height"],
        sock_radius=ctx.geo["sock_radius"],
        stick_radius=ctx.geo["stick_radius"],
    )
    for part, detail in (("sock", "sock"), ("rod", "rod at the pivot")):
        found.report(Check.RACK_SLOT, np.where(over, -margins[part], -np.inf), 1e-9, index, detail)
    floor = np.where(over[:, None], -margins["floor"], -np.inf)
    found.report(Check.RACK_FLOOR, floor, 1e-9, index)
