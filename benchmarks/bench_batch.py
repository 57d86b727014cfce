"""Batch planning's throughput over workers and backends, against the persistent planner.

Run: ``python benchmarks/bench_batch.py [--requests 200] [--no-ray]``.

The requests: grasps of five items that plan, on supports 0-10 mm high, lifted 20-40 mm,
cycled to ``--requests`` (45 different ones). Figures, wall clock on this machine:

- the persistent planner in this process (``backend="inline"``) after one warm-up grasp per
  item: the median time per request, its solve's median, and the throughput;
- a pool of 1 and of 2 processes, and 2 Ray actors: the throughput end to end (the workers'
  start and their first build of each problem included), the speed-up of 2 workers over 1,
  and the median time per request in a worker against the persistent planner's.

The issue's targets: 2 workers at >= 1.7x the throughput of 1 on the 2-core machine, and a
request in a worker within 20 % of the persistent planner's.
"""

from __future__ import annotations

import argparse
import statistics
import time

from hashi_plan.batch import parse_request, plan_many
from hashi_plan.planner import Planner

ITEMS = ("grape", "sushi_roll", "cooked_scallop", "shrimp_medium", "salmon_sashimi")
SUPPORTS_MM = (0.0, 5.0, 10.0)
LIFTS_MM = (20.0, 30.0, 40.0)


def requests(n: int) -> list:
    """``n`` grasp requests cycling over the items, yaws and supports."""
    combos = [(i, s, lift) for s in SUPPORTS_MM for lift in LIFTS_MM for i in ITEMS]
    chosen = [combos[k % len(combos)] for k in range(n)]
    return [parse_request(_doc(*combo), k + 1) for k, combo in enumerate(chosen)]


def _doc(item: str, support_mm: float, lift_mm: float) -> dict:
    """A grasp request of ``item`` on a support ``support_mm`` high, lifted ``lift_mm``."""
    pose = {"support_height": {"value": support_mm, "unit": "mm"}}
    return {
        "kind": "grasp",
        "item": item,
        "pose": pose,
        "options": {"lift": {"value": lift_mm, "unit": "mm"}},
    }


def run(label: str, batch: list, **options) -> tuple[float, list]:
    start = time.perf_counter()
    results = plan_many(batch, **options)
    elapsed = time.perf_counter() - start
    statuses = {s: sum(r.status == s for r in results) for s in ("planned", "refused", "failed")}
    walls = [r.timing["wall_s"] for r in results if r.status == "planned"]
    print(
        f"{label:<22} {len(batch) / elapsed:6.2f} requests/s  ({elapsed:6.1f} s; per request "
        f"{statistics.median(walls) * 1e3:6.1f} ms median; {statuses})"
    )
    return len(batch) / elapsed, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=200)
    parser.add_argument("--no-ray", action="store_true", help="leave Ray out")
    args = parser.parse_args()
    batch = requests(args.requests)
    planner = Planner()
    for item in ITEMS:  # one warm-up per item: the persistent planner, as a worker ends up
        planner.grasp(item)
    inline_rate, inline = run("persistent planner", batch, backend="inline", planner=planner)
    solves = [r.timing["solve_s"] for r in inline if r.status == "planned"]
    base = statistics.median(r.timing["wall_s"] for r in inline if r.status == "planned")
    print(f"  its solve {statistics.median(solves) * 1e3:.1f} ms median")
    rates = {}
    for label, options in (
        ("1 process", {"workers": 1}),
        ("2 processes", {"workers": 2}),
        *(() if args.no_ray else (("2 Ray actors", {"workers": 2, "backend": "ray"}),)),
    ):
        rates[label], results = run(label, batch, planner=planner, **options)
        per = statistics.median(r.timing["wall_s"] for r in results if r.status == "planned")
        print(f"  per request {per / base - 1.0:+.0%} against the persistent planner's")
    print(f"2 processes over 1: {rates['2 processes'] / rates['1 process']:.2f}x (target 1.7x)")
    if "2 Ray actors" in rates:
        print(f"2 Ray actors over 1 process: {rates['2 Ray actors'] / rates['1 process']:.2f}x")
    print(f"(the persistent planner alone: {inline_rate:.2f} requests/s)")


if __name__ == "__main__":
    main()
