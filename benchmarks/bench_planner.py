"""End-to-end latency of the persistent planner against building each problem afresh.

Run: ``python benchmarks/bench_planner.py [--repeats 3] [--quick]``.

Each figure is a median of repeated calls, wall clock on this machine, end to end: the scene,
the closed-form refusals, the problem (taken from the planner, or built afresh), the solve,
the plan's assembly and its independent re-check.

- grasp, another item each call: ``Planner.grasp`` over a cycle of items after one warm-up
  call, against ``build_grasp`` without the planner's kept problems (what every call cost
  before the planner kept them);
- re-plan, changed mass: the grape 10 % heavier, warm-started from the grape's plan;
- transport: the paper's protocol (159 knots), another item each call;
- roll: a 90 degree stroke of the cooked scallop about z after its grasp, the grasp planned
  once (``roll 90 deg stroke``) or in every call (``grasp + roll 90 deg``); both kept;
- flip: the sushi roll turned over on the support (kept after the first call);
- first call: a fresh ``python`` process importing hashi_plan and planning one grasp;
- ``hashi-plan --help``: a fresh process printing the command line's help.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import subprocess
import sys
import time

import numpy as np

from hashi_plan.items import load_item
from hashi_plan.planner import Planner
from hashi_plan.primitives.grasp.problem import GraspOptions, build_grasp
from hashi_plan.primitives.grasp.solve import solve_grasp

ITEMS = ("grape", "sushi_roll", "cooked_scallop", "salmon_sashimi", "broccoli")
TRANSPORT_ITEMS = ("grape", "sushi_roll", "salmon_sashimi")
TARGETS_MS = {
    "grasp, another item each call": 60,
    "grasp, built afresh each call": None,
    "re-plan, changed mass (warm)": 15,
    "transport, another item each call": 250,
    "roll 90 deg stroke": 120,
    "grasp + roll 90 deg": None,
    "flip": 400,
    "first call in a fresh process": 1500,
    "hashi-plan --help": 250,
}


def _median_ms(calls) -> tuple[float, float, float]:
    """Median, least and most wall time of each of ``calls`` [ms]."""
    times = []
    for call in calls:
        start = time.perf_counter()
        call()
        times.append(1e3 * (time.perf_counter() - start))
    return statistics.median(times), min(times), max(times)


def _process_ms(code: list[str], repeats: int) -> tuple[float, float, float]:
    def run():
        subprocess.run(code, check=True, capture_output=True)

    return _median_ms([run] * repeats)


def measure(repeats: int, quick: bool) -> dict[str, tuple[float, float, float]]:
    planner = Planner()
    figures = {}
    planner.grasp("grape")  # the first call builds the grasp's problem
    cycle = [load_item(name) for name in ITEMS] * repeats
    figures["grasp, another item each call"] = _median_ms(
        [lambda item=item: planner.grasp(item) for item in cycle]
    )
    robot = planner.robot
    figures["grasp, built afresh each call"] = _median_ms(
        [lambda item=item: solve_grasp(robot, build_grasp(robot, item)) for item in cycle[:3]]
    )
    grape = load_item("grape")
    plan = planner.grasp(grape)
    heavier = dataclasses.replace(grape, mass=1.1 * grape.mass)
    figures["re-plan, changed mass (warm)"] = _median_ms(
        [lambda: planner.grasp(heavier, warm_start=plan)] * (3 * repeats)
    )
    transport = GraspOptions(transport=True)
    planner.grasp("grape", transport)
    figures["transport, another item each call"] = _median_ms(
        [lambda name=name: planner.grasp(name, transport) for name in TRANSPORT_ITEMS * repeats]
    )
    if not quick:
        scallop = load_item("cooked_scallop")
        held = planner.grasp(scallop)
        planner.roll(scallop, np.radians(90.0), "z", grasp=held)  # builds the stroke's problem
        figures["roll 90 deg stroke"] = _median_ms(
            [lambda: planner.roll(scallop, np.radians(90.0), "z", grasp=held)] * (3 * repeats)
        )
        figures["grasp + roll 90 deg"] = _median_ms(
            [lambda: planner.roll(scallop, np.radians(90.0), "z")] * repeats
        )
        figures["flip"] = _median_ms([lambda: planner.flip("sushi_roll")] * repeats)
    first = "import hashi_plan; hashi_plan.Planner().grasp('grape')"
    figures["first call in a fresh process"] = _process_ms([sys.executable, "-c", first], repeats)
    figures["hashi-plan --help"] = _process_ms(
        [sys.executable, "-m", "hashi_plan", "--help"], 5 * repeats
    )
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="repeats of each call")
    parser.add_argument("--quick", action="store_true", help="leave out the roll and the flip")
    args = parser.parse_args()
    figures = measure(args.repeats, args.quick)
    print(f"{'call':<36} {'median':>10} {'range':>17} {'target':>8}")
    for name, (median, low, high) in figures.items():
        target = TARGETS_MS.get(name)
        goal = "" if target is None else f"{target:>5} ms"
        print(f"{name:<36} {median:>7.0f} ms {low:>7.0f}-{high:<6.0f}ms {goal:>8}")


if __name__ == "__main__":
    main()
