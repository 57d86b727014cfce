"""The least squeeze a grasp needs as the wrist tilts: where the angled grasp and the scoop
could gain, and where they cannot.

Run: ``python benchmarks/sweep_tilt.py [--item NAME ...] [--rack SLOT,HEIGHT] [--step DEG]
[--plan]``.

Per item it prints, at each wrist tilt from 0 to 90 degrees (the tilt about the horizontal
axis across the grasp line, the grasp line and the sticks turning together), the
feasibility query's least squeeze (the larger normal force the grasp needs, [N]) over what
the tightest force limit allows, or the binding limit that refuses it. The query's
conditions are necessary ones, a lower bound; with ``--plan`` each tilt is planned instead
(the full problem, on the persistent planner) and the cell is the plan's peak squeeze [N]
and peak sensor torque [mN m]. The pinch is the tilt
0; past the tilt where the lower sock meets the support (or, over a rack, its rails) the
grasp is refused: that tilt is the deepest the lower sock wedges under the item, the scoop's
geometry. A measurement tool for the design record (``docs/strategies.md``), not a test.
"""

from __future__ import annotations

import argparse

import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.items import available_items, load_item
from hashi_plan.planner import Planner
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.rack import Rack


def cell(planner: Planner, item, tilt: float, rack: Rack | None) -> str:
    """One tilt's verdict: least / allowed squeeze [N], or the binding limit."""
    try:
        verdict = planner.feasible(item, GraspOptions(wrist_tilt=tilt, rack=rack))
    except PlanningError as err:  # the scene itself refuses it (e.g. the item off the rack)
        return str(err.limit)
    if verdict.feasible:
        return f"{verdict.least_squeeze:.3f}/{verdict.allowed_squeeze:.3f}"
    if np.isfinite(verdict.least_squeeze):
        return f"{verdict.least_squeeze:.3f}>{verdict.allowed_squeeze:.3f}"
    return str(verdict.limit)


def planned(planner: Planner, item, tilt: float, rack: Rack | None) -> str:
    """One tilt's plan: its peak squeeze [N] and peak sensor torque [mN m], or the limit
    that refuses it."""
    try:
        plan = planner.grasp(item, GraspOptions(wrist_tilt=tilt, rack=rack))
    except PlanningError as err:  # no limit named: the solver found no motion at all
        return str(err.limit or "infeasible")
    return f"{plan.peak_squeeze:.3f}/{plan.peak_sensor_torque * 1e3:.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--item", action="append", help="an item (default: every shipped one)")
    parser.add_argument("--rack", help="SLOT,HEIGHT [mm]: the item on a rack")
    parser.add_argument("--step", type=float, default=10.0, help="tilt step [deg]")
    parser.add_argument("--plan", action="store_true", help="plan each tilt (the full problem)")
    args = parser.parse_args()
    rack = None
    if args.rack:
        slot, height = (float(v) * 1e-3 for v in args.rack.split(","))
        rack = Rack(slot=slot, height=height)
    planner = Planner()
    tilts = np.arange(0.0, 90.0 + 1e-9, args.step)
    print("item".ljust(16) + "".join(f" {t:>13.0f}" for t in tilts))
    for name in args.item or available_items():
        item = load_item(name)
        verdict = planned if args.plan else cell
        cells = [verdict(planner, item, np.radians(t), rack) for t in tilts]
        print(name.ljust(16) + "".join(f" {c:>13}" for c in cells), flush=True)


if __name__ == "__main__":
    main()
