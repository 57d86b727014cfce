"""The planning service's latency against the library call it wraps.

Run: ``python benchmarks/bench_service.py [--repeats 30]``.

Starts ``hashi-plan serve --port 0``, warms it with one grasp of each item, then times
``--repeats`` grasp requests cycling over the items from a real HTTP client
(``http.client``, one connection per request as a C++ caller with a fresh socket would),
against the same grasps through :meth:`hashi_plan.Planner.plan` in this process (warmed the
same way). Both include the solve and the re-check; the service adds the HTTP, the JSON of
the request, and the plan document's JSON (``plan_file``) in the answer. Medians and p90,
wall clock on this machine. The issue's target: the service's p50 within 10 ms of the
library's.
"""

from __future__ import annotations

import argparse
import http.client
import json
import statistics
import subprocess
import time

import numpy as np

from hashi_plan.planner import Planner

ITEMS = ("grape", "sushi_roll", "cooked_scallop", "shrimp_medium", "salmon_sashimi")


def ask(port: int, document: dict) -> dict:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
    try:
        connection.request("POST", "/plan", body=json.dumps(document).encode())
        return json.loads(connection.getresponse().read())
    finally:
        connection.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    server = subprocess.Popen(
        ["hashi-plan", "serve", "--port", "0"], stdout=subprocess.PIPE, text=True
    )
    try:
        port = int(server.stdout.readline().split()[2].rsplit(":", 1)[1])
        requests = [{"kind": "grasp", "item": ITEMS[k % len(ITEMS)]} for k in range(args.repeats)]
        for item in ITEMS:
            ask(port, {"kind": "grasp", "item": item})
        served = []
        for request in requests:
            start = time.perf_counter()
            answer = ask(port, request)
            served.append(time.perf_counter() - start)
            assert answer["status"] == "planned", answer
    finally:
        server.terminate()
        server.wait(timeout=30)
    planner = Planner()
    for item in ITEMS:
        planner.plan("grasp", item)
    direct = []
    for request in requests:
        start = time.perf_counter()
        planner.plan("grasp", request["item"])
        direct.append(time.perf_counter() - start)
    p50_s, p50_d = statistics.median(served), statistics.median(direct)
    print(f"{args.repeats} grasps, cycling over {len(ITEMS)} items")
    print(f"  service  p50 {p50_s * 1e3:6.1f} ms  p90 {np.percentile(served, 90) * 1e3:6.1f} ms")
    print(f"  library  p50 {p50_d * 1e3:6.1f} ms  p90 {np.percentile(direct, 90) * 1e3:6.1f} ms")
    print(f"  the service's p50 is {(p50_s - p50_d) * 1e3:+.1f} ms off the library's (target 10)")


if __name__ == "__main__":
    main()
