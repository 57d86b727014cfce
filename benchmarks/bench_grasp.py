"""Solve times of the grasp problem, FATROP against IPOPT, cold and warm.

Run: ``python benchmarks/bench_grasp.py [--repeats 5] [--item grape] [--transport]``.

For each solver the NLP is built once (``build``: the CasADi Opti problem; ``setup``: the solver
function, with the SX expansion and its derivatives), then solved repeatedly:

- cold: from the planner's initial guess (straight tip paths, small forces), no duals, with
  the first of :func:`hashi_plan.primitives.grasp.solvers.cold_attempts` (IPOPT: Mehrotra's
  predictor-corrector);
- fallback: the same with the attempt ``plan_grasp`` falls back on (IPOPT's line search and
  safeguarded barrier update; FATROP has none);
- warm: from the cold solution's primal and dual values, with the options
  :func:`hashi_plan.primitives.grasp.solvers.warm_solver_options` gives (a re-plan of the same
  problem);
- changed: the same warm start for the item made 10 % heavier (a re-plan after a small change).

Each solve's iteration count is printed after its time.

Figures are medians over the repeats, wall clock on this machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

import hashi_plan
from hashi_plan.items import load_item
from hashi_plan.primitives.grasp.problem import GraspOptions, build_grasp
from hashi_plan.primitives.grasp.solvers import cold_attempts, warm_solver_options

TARGETS_MS = {"grasp": (60.0, 30.0), "transport": (200.0, 200.0)}  # (cold, warm)


def _timed(fn, args, repeats: int, label: str) -> tuple[tuple[float, int], object]:
    """Median wall time of ``fn(*args)`` over ``repeats`` [s] and its iteration count, and
    its output; a failed solve's time is no figure, so a failure raises."""
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn(*args)
        times.append(time.perf_counter() - start)
    stats = fn.stats()
    if not stats["success"]:
        raise RuntimeError(f"the {label} solve failed: {stats['return_status']}")
    return (statistics.median(times), stats["iter_count"]), out


class _Solve:
    """The problem's kept solver of one configuration as a call (x0, lam_g0) -> (x, lam_g),
    at the problem's parameters (:class:`hashi_plan.primitives.core.setup.SetUpNlp`)."""

    def __init__(self, problem, plugin: dict, solver: dict) -> None:
        self.solver = problem.template.nlp.solver(problem.options.solver, plugin, solver)
        self.p = problem.parameters
        self.lbg, self.ubg = problem.template.nlp.bounds(problem.parameters)

    def __call__(self, x0, lam_g0):
        out = self.solver(x0=x0, lam_g0=lam_g0, p=self.p, lbg=self.lbg, ubg=self.ubg)
        return out["x"], out["lam_g"]

    def stats(self) -> dict:
        return self.solver.stats()


def measure(robot, item, options: GraspOptions, repeats: int) -> dict:
    start = time.perf_counter()
    problem = build_grasp(robot, item, options)
    build = time.perf_counter() - start
    nlp = problem.template.nlp
    start = time.perf_counter()
    attempts = cold_attempts(options)
    cold_fn = _Solve(problem, *attempts[0][1])
    setup = time.perf_counter() - start
    cold_start = (problem.x0, np.zeros(nlp.ng))
    figures = {"knots": len(problem.scene.times), "nx": nlp.nx, "ng": nlp.ng}
    figures["build"], figures["setup"] = build, setup
    figures["cold"], solution = _timed(cold_fn, cold_start, repeats, "cold")
    figures["fallback"] = (float("nan"), 0)
    if len(attempts) > 1:
        fallback_fn = _Solve(problem, *attempts[1][1])
        figures["fallback"], _ = _timed(fallback_fn, cold_start, repeats, "fallback")
    warm_fn = _Solve(problem, *warm_solver_options(options))
    figures["warm"], _ = _timed(warm_fn, solution, repeats, "warm")
    heavier = dataclasses.replace(item, mass=1.1 * item.mass)
    changed_fn = _Solve(build_grasp(robot, heavier, options), *warm_solver_options(options))
    figures["changed"], _ = _timed(changed_fn, solution, repeats, "changed")
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--item", default="grape")
    parser.add_argument("--transport", action="store_true", help="also the transport protocol")
    args = parser.parse_args()
    robot = hashi_plan.load_robot()
    item = load_item(args.item)
    cases = [("grasp", GraspOptions())]
    if args.transport:
        cases.append(("transport", GraspOptions(transport=True)))
    print(f"grasp problem solve times, item {item.name!r}, median of {args.repeats} [ms]")
    print(
        f"{'case':<10} {'solver':<7} {'knots':>5} {'vars':>6} {'cons':>6} {'build':>7} "
        f"{'setup':>7} {'cold':>10} {'fallback':>10} {'warm':>10} {'changed':>10}   "
        "target cold/warm"
    )
    for name, options in cases:
        for solver in ("fatrop", "ipopt"):
            solver_options = dataclasses.replace(options, solver=solver)
            m = measure(robot, item, solver_options, args.repeats)
            cold_t, warm_t = TARGETS_MS[name]
            keys = ("cold", "fallback", "warm", "changed")
            solves = " ".join(f"{m[key][0] * 1e3:>6.1f} ({m[key][1]:>2})" for key in keys)
            print(
                f"{name:<10} {solver:<7} {m['knots']:>5} {m['nx']:>6} {m['ng']:>6} "
                f"{m['build'] * 1e3:>7.0f} {m['setup'] * 1e3:>7.0f} {solves}   "
                f"{cold_t:g}/{warm_t:g}"
            )


if __name__ == "__main__":
    main()
