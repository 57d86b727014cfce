"""Every shipped item through the grasp protocols: what plans, what holds in MuJoCo, what is
refused and by which limit.

Run: ``python benchmarks/sweep_items.py [--protocol lift|transport|rotate ...] [--verify]
[--item NAME ...] [--sensor-limit range|proof]``.

Per item and protocol it prints the plan's peak squeeze [N] and peak sensor torque [mN m]
(the largest component on either stick), with ``--verify`` the MuJoCo verdict, or the
refusal's binding limit with what the grasp needs and what the limit allows. A measurement
tool for the design record (``docs/results.md``), not a test.
"""

from __future__ import annotations

import argparse
import dataclasses

from hashi_plan.errors import PlanningError
from hashi_plan.items import available_items, load_item
from hashi_plan.planner import Planner
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.robot.limits import SENSOR_LIMITS
from hashi_plan.verify import verify_plan

PROTOCOLS = {
    "lift": GraspOptions(),
    "transport": GraspOptions(transport=True),
    "rotate": GraspOptions(transport=True, rotate=True),
}


def sweep(planner: Planner, names, protocols, verify: bool, sensor_limit: str) -> None:
    for name in names:
        item = load_item(name)
        for protocol in protocols:
            options = dataclasses.replace(PROTOCOLS[protocol], sensor_limit=sensor_limit)
            try:
                plan = planner.grasp(item, options)
            except PlanningError as err:
                needed = "" if err.needed is None else f" needs {err.needed:.3g}"
                allowed = "" if err.allowed is None else f", allows {err.allowed:.3g}"
                print(f"{name:<16} {protocol:<9} refused: {err.limit}{needed}{allowed}")
                continue
            squeeze, torque = plan.peak_squeeze, plan.peak_sensor_torque
            verdict = ""
            if verify:
                result = verify_plan(planner.robot, plan)
                verdict = (
                    "  verify PASS"
                    if result.passed
                    else f"  verify FAIL: {'; '.join(result.reasons)}"
                )
            print(
                f"{name:<16} {protocol:<9} planned: squeeze {squeeze:.3f} N, sensor torque "
                f"{torque * 1e3:.1f} mN m{verdict}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", nargs="+", choices=sorted(PROTOCOLS), default=["lift"])
    parser.add_argument("--item", nargs="+", help="items (default: every shipped item)")
    parser.add_argument("--verify", action="store_true", help="judge each plan in MuJoCo")
    parser.add_argument("--sensor-limit", choices=SENSOR_LIMITS, default="range")
    args = parser.parse_args()
    names = args.item or available_items()
    sweep(Planner(), names, args.protocol, args.verify, args.sensor_limit)


if __name__ == "__main__":
    main()
