"""Solve times of the grasp problem, FATROP against IPOPT, cold and warm.

Run: ``python benchmarks/bench_grasp.py [--repeats 5] [--item grape] [--transport]``.

For each solver the NLP is built once (``build``: the CasADi Opti problem; ``setup``: the solver
function, with the SX expansion and its derivatives), then solved repeatedly:

- cold: from the planner's initial guess (straight tip paths, small forces), no duals;
- warm: from the previous solution's primal and dual values (IPOPT with
  ``warm_start_init_point``), as when re-planning after a small change.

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
from hashi_plan.ocp.grasp import GraspOptions, build_grasp
from hashi_plan.ocp.solve import solver_options, warm_ipopt_options

TARGETS_MS = {"grasp": (60.0, 30.0), "transport": (200.0, 200.0)}  # (cold, warm)


def _median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def measure(robot, item, options: GraspOptions, repeats: int) -> dict[str, float]:
    start = time.perf_counter()
    problem = build_grasp(robot, item, options)
    build = time.perf_counter() - start
    opti = problem.opti
    plugin, solver = solver_options(options)
    opti.solver(options.solver, plugin, solver)
    start = time.perf_counter()
    cold_fn = opti.to_function("cold", [opti.x, opti.lam_g], [opti.x, opti.lam_g])
    setup = time.perf_counter() - start
    x0 = np.asarray(opti.debug.value(opti.x, opti.initial())).ravel()
    lam0 = np.zeros(opti.ng)
    cold, (x_sol, lam_sol) = _median_time(lambda: cold_fn(x0, lam0), repeats)
    warm_solver = warm_ipopt_options(solver) if options.solver == "ipopt" else solver
    opti.solver(options.solver, plugin, warm_solver)
    warm_fn = opti.to_function("warm", [opti.x, opti.lam_g], [opti.x, opti.lam_g])
    warm, _ = _median_time(lambda: warm_fn(x_sol, lam_sol), repeats)
    return {
        "knots": len(problem.scene.times),
        "nx": opti.nx,
        "ng": opti.ng,
        "build": build,
        "setup": setup,
        "cold": cold,
        "warm": warm,
    }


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
        f"{'case':<10} {'solver':<7} {'knots':>5} {'vars':>6} {'cons':>6} {'build':>8} "
        f"{'setup':>8} {'cold':>8} {'warm':>8}   target cold/warm"
    )
    for name, options in cases:
        for solver in ("fatrop", "ipopt"):
            m = measure(robot, item, dataclasses.replace(options, solver=solver), args.repeats)
            cold_t, warm_t = TARGETS_MS[name]
            print(
                f"{name:<10} {solver:<7} {m['knots']:>5} {m['nx']:>6} {m['ng']:>6} "
                f"{m['build'] * 1e3:>8.0f} {m['setup'] * 1e3:>8.0f} {m['cold'] * 1e3:>8.1f} "
                f"{m['warm'] * 1e3:>8.1f}   {cold_t:g}/{warm_t:g}"
            )


if __name__ == "__main__":
    main()
