"""The in-hand lists of the design record (``docs/results.md``): each roll and flip planned,
re-checked, and judged in MuJoCo, or the refusal with its binding limit.

Run: ``python benchmarks/sweep_in_hand.py [--rolls] [--flips] [--solver ipopt|fatrop]``
(both lists when neither is named).

A measurement tool for the design record, not a test: it prints one line per case, the
stroke's iterations and the MuJoCo verdict (the item's final position and turn off the plan).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.plan.check import check_plan
from hashi_plan.planner import Planner
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.roll.problem import RollOptions
from hashi_plan.verify import verify_plan

#: (item, degrees, axis) of the rolls ``docs/results.md`` lists as passing with IPOPT.
ROLLS = (
    *(
        (name, deg, "z")
        for name in ("cooked_scallop", "shrimp_small", "shrimp_medium", "broccoli")
        for deg in (30, 60)
    ),
    ("edamame", 30, "z"),
    ("edamame", 54, "z"),
    ("grape", 30, "z"),
    *(
        (name, 30, "y")
        for name in (
            "grape",
            "sushi_roll",
            "shrimp_small",
            "shrimp_medium",
            "edamame",
            "broccoli",
            "potsticker",
        )
    ),
    ("grape", 45, "y"),
    ("grape", 49, "y"),
    ("edamame", 58, "y"),
    ("edamame", 60, "y"),
    ("cooked_scallop", 90, "z"),
    ("cooked_scallop", 135, "z"),
    ("cooked_scallop", 180, "z"),
)
#: (item, end) of the flips ``docs/results.md`` lists.
FLIPS = (
    ("sushi_roll", "place"),
    ("sushi_roll", "hold"),
    ("potsticker", "place"),
    ("salmon_sashimi", "place"),
    *((f"silicone_{name}", "place") for name in ("0040", "0045", "0050", "a83", "a95")),
)


def _report(robot, label: str, plan_call) -> None:
    start = time.perf_counter()
    try:
        plan = plan_call()
    except PlanningError as err:
        print(f"{label:<34} refused ({err.limit}): {err}")
        return
    took = time.perf_counter() - start
    lines = check_plan(plan)
    result = verify_plan(robot, plan)
    verdict = "PASS" if result.passed else f"FAIL {result.reasons}"
    print(
        f"{label:<34} {plan.solver['iterations']:>3} its {took:5.2f} s, check "
        f"{'ok' if not lines else str(lines[0])}, verify {verdict}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rolls", action="store_true")
    parser.add_argument("--flips", action="store_true")
    parser.add_argument("--solver", choices=("ipopt", "fatrop"), default="ipopt")
    args = parser.parse_args()
    both = not (args.rolls or args.flips)
    planner = Planner()
    robot = planner.robot
    if args.rolls or both:
        options = RollOptions(solver=args.solver)
        for name, deg, axis in ROLLS:
            _report(
                robot,
                f"roll {name} {deg} deg about {axis}",
                lambda: planner.roll(name, np.radians(deg), axis, options),  # noqa: B023
            )
    if args.flips or both:
        for name, end in FLIPS:
            options = FlipOptions(end=end, solver=args.solver)
            _report(robot, f"flip {name} {end}", lambda: planner.flip(name, options))  # noqa: B023


if __name__ == "__main__":
    main()
