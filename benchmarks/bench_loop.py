"""The closed loop's compute time per bus period, against the 10 ms period and the issue's
5 ms p99.

Run: ``python benchmarks/bench_loop.py [--items sushi_roll grape] [--repeats 5]
[--beside-replans]``.

For each item: plans its transport, then runs :class:`hashi_plan.control.SqueezeLoop` over
the stream from the lift on, on readings replayed at 1 kHz (a recording of the sensor chain's
noise about zero: the loop's work does not depend on the values) and the stream's own goals
as the measured joints. Each period is timed by the loop itself (from the source's read to
the command: the average of the period's samples, the two contact estimates, the law, and
the pressed tips through the IK and the ticks). Per item, the p50 and p99 over all periods
of ``--repeats`` runs, wall clock on this machine, one thread.

``--beside-replans``: meanwhile a second thread, with a robot and planner of its own as on
the servos (:mod:`hashi_plan.control.replan`), re-plans the item's transport back to back,
warm-started, its mass 20 % up: the loop's times then include sharing the interpreter with a
re-plan, and the re-plans' own times (median and most) are printed too, with how many the
limits refused (the potsticker 20 % heavier needs more than the sensors' range).
"""

from __future__ import annotations

import argparse
import dataclasses
import threading
import time
from contextlib import contextmanager

import numpy as np

from hashi_plan.control import RecordedSource, SqueezeLoop
from hashi_plan.control.loop import squeeze_ceiling
from hashi_plan.control.sensor import SensorModel
from hashi_plan.errors import PlanningError
from hashi_plan.execute.stream import build_stream
from hashi_plan.items import load_item
from hashi_plan.planner import Planner
from hashi_plan.trials import PROTOCOLS


def loop_times(planner: Planner, name: str, repeats: int) -> np.ndarray:
    """Every period's compute time [ms] over ``repeats`` runs of ``name``'s transport."""
    robot, item, options = planner.robot, load_item(name), PROTOCOLS["transport"]
    plan = planner.grasp(item, options)
    stream = build_stream(robot, plan)
    ceiling = squeeze_ceiling(robot, item, options)
    goals = [
        np.stack([robot.ticks_to_joints(s, stream.goal[k, 3 * s : 3 * s + 3]) for s in (0, 1)])
        for k in range(len(stream.t))
    ]
    times = np.arange(0.0, stream.t[-1] + 0.01, 1e-3)
    counts = SensorModel().resolution
    noise = np.random.default_rng(0).normal(0.0, 0.5, (len(times), 2, 6))
    readings = np.round(noise) * counts
    out = []
    for _ in range(repeats):
        loop = SqueezeLoop(robot, plan, RecordedSource(times, readings), ceiling=ceiling)
        for k in range(len(stream.t)):
            loop.command(float(stream.t[k]), goals[k], goals[max(k - 1, 0)])
        out.append(loop.trace().loop_ms)
    return np.concatenate(out)


@contextmanager
def replanning(name: str):
    """A thread re-planning ``name``'s transport back to back until the block ends; yields
    the list its solve times [s] go to, and the count of re-plans the limits refused (their
    time includes the elastic diagnosis that names the binding limit, as a replanner's)."""
    planner = Planner()  # a robot and planner of its own, as on the servos
    item, options = load_item(name), PROTOCOLS["transport"]
    plan = planner.grasp(item, options)
    heavier = dataclasses.replace(item, mass=1.2 * item.mass)
    times: list[float] = []
    refused = [0]

    def replan() -> None:
        began = time.perf_counter()
        try:
            planner.grasp(heavier, options, warm_start=plan)
        except PlanningError:
            refused[0] += 1
        times.append(time.perf_counter() - began)

    replan()  # the first warm start sets it up
    times.clear()
    refused[0] = 0
    stop = threading.Event()

    def solve() -> None:
        while not stop.is_set():
            replan()

    thread = threading.Thread(target=solve, name="replan")
    thread.start()
    try:
        yield times, refused
    finally:
        stop.set()
        thread.join()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--items", nargs="+", default=["sushi_roll", "grape", "potsticker"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--beside-replans", action="store_true")
    args = parser.parse_args()
    planner = Planner()
    header = f"{'item':<16} {'periods':>8} {'p50 [ms]':>9} {'p99 [ms]':>9} {'max [ms]':>9}"
    print(header + ("   re-plans, median / most [s]" if args.beside_replans else ""))
    for name in args.items:
        solves: list[float] = []
        refused = [0]
        if args.beside_replans:
            with replanning(name) as (solves, refused):
                ms = loop_times(planner, name, args.repeats)
        else:
            ms = loop_times(planner, name, args.repeats)
        p50, p99 = np.percentile(ms, [50, 99])
        line = f"{name:<16} {len(ms):>8} {p50:>9.3f} {p99:>9.3f} {ms.max():>9.3f}"
        if solves:
            line += f"   {len(solves)}, {np.median(solves):.3f} / {max(solves):.3f}"
            line += f" ({refused[0]} refused)" if refused[0] else ""
        print(line)


if __name__ == "__main__":
    main()
