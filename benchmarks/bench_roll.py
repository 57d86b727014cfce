"""Solve times of the roll problem, FATROP against IPOPT, and the reachable stroke.

Run: ``python benchmarks/bench_roll.py [--repeats 5] [--items cooked_scallop grape] [--angle 90]``.

For each solver the NLP is built once in the layout that solver takes (``build``: the
parameterised CasADi Opti problem, :mod:`hashi_plan.primitives.roll.template`; ``setup``: the
solver function with the SX expansion and its derivatives), then solved repeatedly from the
planner's initial guess with ``plan_roll``'s options (FATROP's
:data:`~hashi_plan.primitives.roll.stroke.ROLL_FATROP`). The issue's target is 100 ms for a 90
degree roll; a turn beyond one stroke is reported with the
stroke the limits allow (bisection with IPOPT, to 1 degree).

Figures are medians over the repeats, wall clock on this machine.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import hashi_plan
from hashi_plan.errors import PlanningError
from hashi_plan.items import load_item
from hashi_plan.primitives.core.nlp import FATROP_OPTIONS, IPOPT_OPTIONS
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.primitives.roll.problem import RollOptions, build_roll
from hashi_plan.primitives.roll.solve import reachable_angle
from hashi_plan.primitives.roll.stroke import ROLL_FATROP, ROLL_IPOPT


def measure(robot, item, grasp, angle, axis, repeats, solver):
    """Build (a template of its own), set up and solve one stroke ``repeats`` times with
    ``plan_roll``'s options, with room to finish; (build, setup, median solve [s], status)."""
    start = time.perf_counter()
    problem = build_roll(robot, item, grasp, angle, axis, RollOptions(solver=solver))
    build = time.perf_counter() - start
    if solver == "ipopt":
        plugin = {"expand": True, "print_time": False}
        options = {**IPOPT_OPTIONS, **ROLL_IPOPT, "max_iter": 1000}
    else:
        plugin = {"expand": True, "structure_detection": "auto", "print_time": False}
        options = {**FATROP_OPTIONS, **ROLL_FATROP, "max_iter": 1000}
    nlp = problem.template.nlp
    start = time.perf_counter()
    nlp.solver(solver, plugin, options)
    setup = time.perf_counter() - start
    results = [
        nlp.solve(solver, plugin, options, x0=problem.x0, p=problem.parameters)
        for _ in range(repeats)
    ]
    status = f"{results[-1].status}, {results[-1].iterations} iterations"
    return build, setup, statistics.median(r.solve_time_s for r in results), status


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--items",
        nargs="+",
        default=["cooked_scallop", "broccoli", "grape"],
        help="items to roll (the cooked scallop rolls about z only; the grape's stroke "
        "does not reach 90 degrees)",
    )
    parser.add_argument("--angle", type=float, default=90.0, help="[deg]")
    args = parser.parse_args()
    robot = hashi_plan.load_robot()
    for name in args.items:
        bench_item(robot, load_item(name), args)


def bench_item(robot, item, args) -> None:
    """Print the solve times of ``item``'s 30 degree and ``args.angle`` rolls about both axes,
    and the reach of each."""
    grasp = plan_grasp(robot, item)
    stroke = RollOptions().duration
    print(f"roll of {item.name}, {stroke:g} s stroke, medians of {args.repeats}")
    for axis in ("y", "z"):
        try:
            build_roll(robot, item, grasp, 0.1, axis)
        except PlanningError as err:
            print(f"  axis {axis}: {err}")
            continue
        for deg in (30.0, args.angle):
            for solver in ("fatrop", "ipopt"):
                build, setup, cold, status = measure(
                    robot, item, grasp, np.radians(deg), axis, args.repeats, solver
                )
                print(
                    f"  axis {axis} {deg:5.1f} deg {solver:<6}: build {build * 1e3:6.0f} ms, "
                    f"setup {setup * 1e3:6.0f} ms, solve {cold * 1e3:6.0f} ms ({status}; "
                    "target 100 ms for 90 deg)"
                )
        try:
            reach = reachable_angle(robot, item, grasp, axis, np.radians(180.0))
            print(f"  axis {axis}: one stroke reaches {np.degrees(reach):.0f} deg")
        except PlanningError as err:
            print(f"  axis {axis}: {err}")


if __name__ == "__main__":
    main()
