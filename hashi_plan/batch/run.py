"""Plan many requests: ``plan_many`` (all results, in request order) and ``stream_plans`` (each
result as it finishes), in this process, a pool of processes or on Ray, resumable into a
results folder.

Example:
    >>> from hashi_plan.batch import plan_many
    >>> requests = [{"kind": "grasp", "item": name} for name in ("grape", "sushi_roll")]
    >>> for result in plan_many(requests, workers=2):
    ...     print(result.index, result.status, result.limit)
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from hashi_plan.batch.backends import BACKENDS, run_inline, run_processes
from hashi_plan.batch.request import BatchRequest, as_requests
from hashi_plan.batch.result import BatchResult
from hashi_plan.batch.store import ResultStore
from hashi_plan.errors import InputError
from hashi_plan.planner import Planner


def stream_plans(
    requests: Iterable[Any],
    *,
    workers: int = 1,
    backend: str = "process",
    planner: Planner | None = None,
    verify: bool = False,
    out: str | Path | None = None,
    ray_address: str | None = None,
) -> Iterator[BatchResult]:
    """Plan every request; yield each result as it finishes (in no fixed order).

    Args:
        requests: :class:`~hashi_plan.batch.request.BatchRequest` s (e.g. from
            :func:`~hashi_plan.batch.request.read_requests`), tasks, or request documents
            (dicts of the ``hashi-request/1`` form).
        workers: how many planners work at once (``inline``: 1).
        backend: ``"inline"`` (this process), ``"process"`` (a pool of processes) or
            ``"ray"`` (Ray actors; the ``ray`` extra).
        planner: the planner whose robot every worker plans for (``None``: the default
            robot's); ``inline`` uses it, the others a copy each.
        verify: also run each plan in MuJoCo; a plan that fails it is ``failed``.
        out: a results folder (:class:`~hashi_plan.batch.store.ResultStore`): each result is
            recorded there as it finishes, and the requests already recorded are skipped
            (not yielded).
        ray_address: with ``backend="ray"``, a running cluster's address (``"auto"``);
            ``None`` starts Ray on this machine for the batch.

    Raises:
        InputError: a bad worker count, backend or results folder, or Ray not installed;
            before anything is planned.
    """
    todo = as_requests(requests)
    _check(workers, backend, ray_address)
    store = None if out is None else ResultStore(out)
    if store is not None:
        todo, _ = store.pending(todo)
    planner = planner or Planner()
    return _recorded(
        _backend(
            planner, todo, workers=workers, backend=backend, verify=verify, address=ray_address
        ),
        store,
    )


def plan_many(requests: Iterable[Any], **options: Any) -> list[BatchResult]:
    """Plan every request (:func:`stream_plans`, with its options); the results in request
    order. With ``out``, the requests recorded by an earlier run are not planned again:
    their recorded results (without their plans in memory) take their place."""
    todo = as_requests(requests)
    kept: list[BatchResult] = []
    if options.get("out") is not None:
        _, kept = ResultStore(options["out"]).pending(todo)
    results = {result.index: result for result in kept}
    results.update((result.index, result) for result in stream_plans(todo, **options))
    return [results[request.index] for request in todo]


def _recorded(results: Iterator[BatchResult], store: ResultStore | None) -> Iterator[BatchResult]:
    """``results``, each recorded in ``store`` first (if any); the backend stopped when the
    caller stops iterating."""
    try:
        for result in results:
            yield result if store is None else store.write(result)
    finally:
        results.close()
        if store is not None:
            store.close()


def _check(workers: int, backend: str, address: str | None) -> None:
    if backend not in BACKENDS:
        raise InputError(f"backend {backend!r}; valid: {list(BACKENDS)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be a whole number >= 1, got {workers!r}")
    if backend == "inline" and workers != 1:
        raise InputError(f"the inline backend has one worker, got workers={workers}")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise InputError('backend "ray" needs Ray: pip install -e ".[ray]"')
    if address is not None and backend != "ray":
        raise InputError(f"a Ray address ({address!r}) needs backend 'ray', not {backend!r}")


def _backend(
    planner: Planner,
    requests: list[BatchRequest],
    *,
    workers: int,
    backend: str,
    verify: bool,
    address: str | None,
) -> Iterator[BatchResult]:
    if backend == "inline" or not requests:
        return run_inline(planner, requests, verify=verify)
    if backend == "process":
        return run_processes(planner, requests, workers=workers, verify=verify)
    from hashi_plan.batch.ray_backend import run_ray  # Ray is optional: imported when asked

    return run_ray(planner, requests, workers=workers, verify=verify, address=address)
