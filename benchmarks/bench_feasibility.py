"""The grasp feasibility query against the full planner: agreement, disagreements, throughput.

Run: ``python benchmarks/bench_feasibility.py [--yaws 0 45 90] [--grasp-yaws 0 20]``.

For every shipped item, item yaw (on top of the planner's default: the narrow side across the
line) and grasp-line yaw, it asks :meth:`hashi_plan.Planner.feasible` and then plans the grasp
(lift, the default protocol), and prints the agreement, every disagreement with the planner's
reason, and the query's and the planner's time per candidate (medians, wall clock here).

Then the vectorised query (:meth:`hashi_plan.Planner.feasible_many`): for each item, 10 000
candidates (item yaws and grasp lines drawn uniformly, seeded) in one call, timed as the
median of five calls; candidates per second on one core, per item and over all.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import hashi_plan
from hashi_plan.errors import PlanningError
from hashi_plan.items import available_items, load_item
from hashi_plan.primitives.core.scene import default_item_yaw
from hashi_plan.primitives.grasp.options import GraspOptions


def sweep(planner, yaws_deg, grasp_yaws_deg):
    """``(candidate, feasibility, planner verdict, planner reason, query s, plan s)`` rows."""
    rows = []
    for name in available_items():
        item = load_item(name)
        for yaw in yaws_deg:
            for grasp_yaw in grasp_yaws_deg:
                options = GraspOptions(
                    item_yaw=default_item_yaw(item) + np.radians(yaw),
                    grasp_yaw=np.radians(grasp_yaw),
                )
                start = time.perf_counter()
                verdict = planner.feasible(item, options)
                query = time.perf_counter() - start
                start = time.perf_counter()
                try:
                    planner.grasp(item, options)
                    planned, reason = True, ""
                except PlanningError as err:
                    planned, reason = False, str(err)
                rows.append(
                    (
                        (name, yaw, grasp_yaw),
                        verdict,
                        planned,
                        reason,
                        query,
                        time.perf_counter() - start,
                    )
                )
    return rows


def throughput(planner, n: int = 10_000, repeats: int = 5) -> dict[str, float]:
    """Candidates per second of one ``feasible_many`` call of ``n`` candidates, per item
    (the median of ``repeats`` calls)."""
    rng = np.random.default_rng(0)
    rates = {}
    for name in available_items():
        item = load_item(name)
        yaws = rng.uniform(-np.pi, np.pi, n)
        lines = rng.uniform(-0.6, 0.6, n)
        planner.feasible_many(item, item_yaws=yaws[:10], grasp_yaws=lines[:10])  # warm up
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            planner.feasible_many(item, item_yaws=yaws, grasp_yaws=lines)
            times.append(time.perf_counter() - start)
        rates[name] = n / statistics.median(times)
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--yaws", type=float, nargs="+", default=[0.0, 45.0, 90.0])
    parser.add_argument("--grasp-yaws", type=float, nargs="+", default=[0.0, 20.0])
    parser.add_argument("--no-sweep", action="store_true", help="only the throughput")
    args = parser.parse_args()
    planner = hashi_plan.Planner()
    rates = throughput(planner)
    slowest = min(rates, key=rates.get)
    print(
        f"feasible_many: {statistics.median(rates.values()):,.0f} candidates/s median over "
        f"{len(rates)} items (slowest {slowest}: {rates[slowest]:,.0f}/s; target 10,000)"
    )
    if args.no_sweep:
        return
    rows = sweep(planner, args.yaws, args.grasp_yaws)
    agree = [r for r in rows if r[1].feasible == r[2]]
    print(f"{len(rows)} candidates: agreement {len(agree) / len(rows):.1%}")
    print(
        f"  query {statistics.median(r[4] for r in rows) * 1e3:.1f} ms, planner "
        f"{statistics.median(r[5] for r in rows) * 1e3:.0f} ms per candidate (medians)"
    )
    wrong_refusals = [r for r in rows if not r[1].feasible and r[2]]
    print(f"  refused by the query but planned: {len(wrong_refusals)} (must be 0)")
    for (name, yaw, grasp_yaw), verdict, planned, reason, _, _ in rows:
        if verdict.feasible != planned:
            said = "feasible" if verdict.feasible else f"refused ({verdict.limit})"
            print(f"  {name} yaw +{yaw:g} line {grasp_yaw:g}: query {said}; planner: {reason}")


if __name__ == "__main__":
    main()
