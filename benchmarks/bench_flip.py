"""Solve times of the flip problem, FATROP and IPOPT side by side, with its build and setup.

Run: ``python benchmarks/bench_flip.py [--repeats 5] [--item sushi_roll]``
(``--item salmon_sashimi`` for the flip in two quarter turns with a regrasp).

For each ending (``place``: released on the support; ``hold``: lifted by the arm) and each
stroke of the flip's strategy (one, or two with a regrasp) the stroke is
laid out once (:func:`hashi_plan.primitives.flip.setup.flip_setup`), the NLP built
(:func:`hashi_plan.primitives.flip.problem.build_flip`, a template of its own), the solver set
up (the SX expansion and its derivatives), then solved repeatedly from the planner's initial
guess, by each solver. The issue's target is 1 s. ``plan_flip`` is the whole
:func:`~hashi_plan.primitives.flip.solve.plan_flip` call, once: layout, build, solver setup, solve,
assembly, the approach and retreat moves and the independent re-check.

Figures are medians over the repeats, wall clock on this machine.
"""

from __future__ import annotations

import argparse
import time

from _timing import median_solve  # benchmarks/ is on sys.path when a script in it runs

import hashi_plan
from hashi_plan.errors import PlanningError
from hashi_plan.items import load_item
from hashi_plan.primitives.core.nlp import FATROP_OPTIONS, IPOPT_OPTIONS
from hashi_plan.primitives.flip.problem import FlipOptions, build_flip
from hashi_plan.primitives.flip.regrasp import Stroke, regrasp_strokes
from hashi_plan.primitives.flip.setup import flip_setup
from hashi_plan.primitives.flip.solve import plan_flip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--item", default="sushi_roll")
    args = parser.parse_args()
    robot = hashi_plan.load_robot()
    item = load_item(args.item)
    print(f"flip of {item.name}, medians of {args.repeats} solves (target 1 s)")
    configurations = {  # plan_flip's options, with room to finish
        "fatrop": (
            {"expand": True, "structure_detection": "auto", "print_time": False},
            {**FATROP_OPTIONS, "max_iter": 1000},
        ),
        "ipopt": ({"expand": True, "print_time": False}, {**IPOPT_OPTIONS, "max_iter": 1000}),
    }
    for end in ("place", "hold"):
        for solver in ("fatrop", "ipopt"):
            options = FlipOptions(end=end, solver=solver)
            try:
                strokes = _strokes(robot, item, options)
            except PlanningError as err:
                print(f"  {end:5s} {solver:6s}: refused: {err}")
                continue
            total = 0.0
            for j, stroke in enumerate(strokes):
                start = time.perf_counter()
                setup = flip_setup(robot, item, stroke.options, **stroke.pose)
                laid = time.perf_counter() - start
                start = time.perf_counter()
                problem = build_flip(robot, item, setup.start, setup.track, stroke.options)
                build = time.perf_counter() - start
                plugin, solver_options = configurations[solver]
                solver_setup, solve, status = median_solve(
                    problem.template.nlp,
                    problem.x0,
                    problem.parameters,
                    args.repeats,
                    solver,
                    plugin,
                    solver_options,
                )
                total += solve
                print(
                    f"  {end:5s} {solver:6s} stroke {j + 1}/{len(strokes)}: "
                    f"{len(setup.track.times)} knots, {problem.template.nx} variables, "
                    f"{problem.template.nlp.ng} constraints; layout {laid * 1e3:.0f} ms, build "
                    f"{build * 1e3:.0f} ms, setup {solver_setup * 1e3:.0f} ms, solve "
                    f"{solve * 1e3:.0f} ms ({status})"
                )
            start = time.perf_counter()
            plan_flip(robot, item, options)
            whole = time.perf_counter() - start
            print(
                f"  {end:5s} {solver:6s}: solves {total * 1e3:.0f} ms in all; "
                f"plan_flip {whole * 1e3:.0f} ms"
            )


def _strokes(robot, item, options: FlipOptions) -> tuple[Stroke, ...]:
    """The strokes ``plan_flip`` would solve: one about one line, or two with a regrasp when
    the item is too thin for one (as ``strategy="auto"`` chooses)."""
    try:
        flip_setup(robot, item, options)
    except PlanningError as err:
        if err.limit != "support clearance":
            raise
        return regrasp_strokes(robot, item, options)
    return (Stroke(options, {}),)


if __name__ == "__main__":
    main()
