"""The batch on Ray: one actor per worker, each holding a planner, on a laptop or a cluster.

Ray is an optional extra (``pip install -e ".[ray]"``); this module is imported only for
``backend="ray"``. ``address=None`` starts a local Ray with ``workers`` CPUs and stops it
after the batch; ``"auto"`` or ``"ray://host:10001"`` joins a running cluster (left running).
An actor runs one request at a time, so the requests are handed out by hand with ``ray.wait``
rather than by ``ray.util.ActorPool``, whose results do not say which request an actor's
failure belongs to.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator

import ray
from ray.exceptions import RayError

from hashi_plan.batch.request import BatchRequest
from hashi_plan.batch.result import BatchResult, lost
from hashi_plan.batch.worker import execute
from hashi_plan.planner import Planner


class PlannerActor:
    """A Ray actor's state: one planner for the whole batch."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner

    def run(self, request: BatchRequest, verify: bool) -> BatchResult:
        """:func:`~hashi_plan.batch.worker.execute` with this actor's planner."""
        return execute(self.planner, request, verify=verify)


def run_ray(
    planner: Planner,
    requests: list[BatchRequest],
    *,
    workers: int,
    verify: bool,
    address: str | None,
) -> Iterator[BatchResult]:
    """Plan the requests on ``workers`` Ray actors; yield each result as it finishes."""
    started = not ray.is_initialized()
    if started:
        quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, **quiet)
        else:
            ray.init(address=address, **quiet)
    try:
        actor = ray.remote(num_cpus=1)(PlannerActor)
        idle = [actor.remote(planner) for _ in range(workers)]
        queue = list(reversed(requests))
        running: dict = {}
        while queue or running:
            while queue and idle:
                handle, request = idle.pop(), queue.pop()
                running[handle.run.remote(request, verify)] = (handle, request)
            ready, _ = ray.wait(list(running), num_returns=1)
            handle, request = running.pop(ready[0])
            try:
                yield ray.get(ready[0])
                idle.append(handle)
            except RayError as err:  # the actor died: its request failed, a new one replaces it
                first = (str(err).strip().splitlines() or [type(err).__name__])[0]
                yield lost(request, f"its Ray actor died while planning it ({first})")
                idle.append(actor.remote(planner))
    finally:
        if started:
            ray.shutdown()
