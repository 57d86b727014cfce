"""``hashi-plan batch``: plan a file of requests into a results folder, resumably."""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import Counter

from hashi_plan.cli import EXIT, SIMULATION
from hashi_plan.cli.options import add_profile_option, robot_from
from hashi_plan.errors import InputError

#: How many failures the final table lists (the records have them all).
SHOWN = 10


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    batch = subparsers.add_parser(
        "batch",
        help="plan every request of a JSON-lines file into a results folder",
        description="Plan each request of REQUESTS (JSON lines, schema hashi-request/1: a task "
        "file's keys) with persistent planners, writing one record per request to "
        "RESULTS/results.jsonl as it finishes and each plan to RESULTS/plans/. A re-run skips "
        "the requests already recorded. A refused, malformed or failed request is a record, "
        "not a stop. Exits 0 when every request has its record, 1 if any failed (solver, "
        "verification, a worker's crash), 130 on Ctrl-C (run it again to resume).",
    )
    batch.add_argument("requests", help="the requests file (JSON lines)")
    batch.add_argument("-o", "--output", required=True, metavar="RESULTS", help="results folder")
    batch.add_argument(
        "--workers", type=int, default=1, help="planners at work at once (default 1)"
    )
    batch.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="plan on Ray actors (the ray extra): 'local' starts Ray on this machine, 'auto' "
        "or an address joins a running cluster",
    )
    batch.add_argument(
        "--verify", action="store_true", help="also run each plan in MuJoCo (slower)"
    )
    add_profile_option(batch)
    batch.set_defaults(func=_run, extensions=SIMULATION)  # it steps MuJoCo


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hashi_plan.batch import ResultStore, read_requests, stream_plans
    from hashi_plan.planner import Planner

    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    requests = read_requests(args.requests)
    if not requests:
        raise InputError(f"{args.requests}: no requests (one JSON object per line)")
    backend = "process" if args.ray is None else "ray"
    address = None if args.ray in (None, "local") else args.ray
    store = ResultStore(args.output)
    todo, kept = store.pending(requests)
    results = stream_plans(
        todo,
        workers=args.workers,
        backend=backend,
        planner=Planner(robot_from(args)),
        verify=args.verify,
        out=args.output,
        ray_address=address,
    )
    fresh, start = [], time.perf_counter()
    # on stderr, and only on a terminal (disable=None): a log gets the table alone
    with tqdm(total=len(todo), unit="request", disable=None, leave=False) as bar:
        try:
            for result in results:
                fresh.append(result)
                bar.update(1)
        except KeyboardInterrupt:
            done = len(kept) + len(fresh)
            print(
                f"hashi-plan batch: interrupted (Ctrl-C); {done} of {len(requests)} requests "
                f"recorded in {store.records_path}; run it again to resume",
                file=sys.stderr,
            )
            return EXIT["interrupted"]
    elapsed = time.perf_counter() - start
    for line in _table(requests, kept, fresh, elapsed, args):
        print(line)
    failed = any(result.status == "failed" for result in [*kept, *fresh])
    return EXIT["failure"] if failed else EXIT["ok"]


def _table(requests, kept, fresh, elapsed: float, args: argparse.Namespace) -> list[str]:
    """The summary printed at the end: counts by status (refusals by limit), the figures."""
    everything = sorted([*kept, *fresh], key=lambda result: result.index)
    counts = Counter(result.status for result in everything)
    limits = Counter(
        result.limit or "unnamed" for result in everything if result.status == "refused"
    )
    lines = [
        f"{len(requests)} requests: {len(fresh)} done now, {len(kept)} recorded before "
        f"(in {args.output})"
    ]
    for status in ("planned", "refused", "invalid", "failed"):
        detail = ", ".join(f"{name} {n}" for name, n in limits.most_common())
        more = f"  ({detail})" if status == "refused" and detail else ""
        lines.append(f"  {status:<8} {counts.get(status, 0):>6}{more}")
    planned = [result.timing for result in fresh if result.status == "planned"]
    walls = [timing["wall_s"] for timing in planned if timing.get("wall_s") is not None]
    solves = [timing["solve_s"] for timing in planned if timing.get("solve_s") is not None]
    if fresh and elapsed > 0:
        kind = "Ray actor" if args.ray else "worker process"
        plural = "" if args.workers == 1 else ("s" if args.ray else "es")
        figures = f"  {len(fresh) / elapsed:.2f} requests/s on {args.workers} {kind}{plural}"
        if walls:
            figures += f"; per plan {statistics.median(walls):.3f} s median"
        if solves:
            figures += f", its solve {statistics.median(solves):.3f} s"
        lines.append(figures)
    failures = [result for result in everything if result.status == "failed"]
    for result in failures[:SHOWN]:
        lines.append(f"  line {result.index} failed: {result.reason}")
    if len(failures) > SHOWN:
        lines.append(f"  ... and {len(failures) - SHOWN} more failed (see the records)")
    return lines
