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

``--beside-replans [thread|process]``: meanwhile a second thread (by default), or a process
of its own, with a robot and planner of its own as on the servos
(:mod:`hashi_plan.control.replan`), re-plans the item's transport back to back,
warm-started, its mass 20 % up: on a thread the loop's times then include sharing the
interpreter with a re-plan; in a process, sharing the machine's cores. The re-plans' own
times (median and most) are printed too, with how many the limits refused (the potsticker
20 % heavier needs more than the sensors' range).
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import queue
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


def _replans(name: str, stop, ready, out) -> None:
    """Re-plan ``name``'s transport back to back, warm-started, its mass 20 % up, until
    ``stop`` is set (after setting ``ready`` once the first warm start has set it up); put
    the solve times [s] and the count the limits refused on ``out``."""
    planner = Planner()  # a robot and planner of its own, as on the servos
    item, options = load_item(name), PROTOCOLS["transport"]
    plan = planner.grasp(item, options)
    heavier = dataclasses.replace(item, mass=1.2 * item.mass)
    times, refused = [], 0
    first = True
    while first or not stop.is_set():
        began = time.perf_counter()
        try:
            planner.grasp(heavier, options, warm_start=plan)
        except PlanningError:
            refused += 0 if first else 1
        if first:
            ready.set()
            first = False
        else:
            times.append(time.perf_counter() - began)
    out.put((times, refused))


@contextmanager
def replanning(name: str, where: str):
    """Re-plans of ``name``'s transport back to back until the block ends, on a thread of
    this process or in a process of their own (``where``); yields the list their solve
    times [s] go to, and the count the limits refused (their time includes the elastic
    diagnosis that names the binding limit, as a replanner's)."""
    times: list[float] = []
    refused = [0]
    if where == "thread":
        stop, ready, out = threading.Event(), threading.Event(), queue.Queue()
        worker = threading.Thread(target=_replans, args=(name, stop, ready, out))
    else:
        context = multiprocessing.get_context("spawn")
        stop, ready, out = context.Event(), context.Event(), context.Queue()
        worker = context.Process(target=_replans, args=(name, stop, ready, out))
    worker.start()
    ready.wait()
    try:
        yield times, refused
    finally:
        stop.set()
        solved, count = out.get()
        worker.join()
        times.extend(solved)
        refused[0] = count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--items", nargs="+", default=["sushi_roll", "grape", "potsticker"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--beside-replans",
        nargs="?",
        const="thread",
        choices=("thread", "process"),
        help="re-plan meanwhile on a thread of this process (the default) or in a process of "
        "its own",
    )
    args = parser.parse_args()
    planner = Planner()
    header = f"{'item':<16} {'periods':>8} {'p50 [ms]':>9} {'p99 [ms]':>9} {'max [ms]':>9}"
    print(header + ("   re-plans, median / most [s]" if args.beside_replans else ""))
    for name in args.items:
        solves: list[float] = []
        refused = [0]
        if args.beside_replans:
            with replanning(name, args.beside_replans) as (solves, refused):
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
