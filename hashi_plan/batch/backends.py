"""Where a batch's requests are planned: in this process, in a pool of processes, or on Ray.

Each backend yields the results as they finish, every request exactly once, whatever happens
to it (:mod:`hashi_plan.batch.worker`). Each of its workers holds one planner for the whole
batch: the caller's :class:`~hashi_plan.planner.Planner` is sent to it, and unpickles there as
the same robot (profile, folder, calibration) with nothing built.

- ``inline``: the caller's planner, in this process, one request after another.
- ``process``: a pool of ``workers`` processes (the standard library's
  ``ProcessPoolExecutor``, started by *spawn*: CasADi, Pinocchio and MuJoCo are not safe to
  fork once loaded). At most two requests per worker are in flight, so that a stop has little
  to cancel. When a worker dies (a crash in a solver's C++), the pool starts again and the
  requests then in flight are planned one at a time: the one that kills its worker alone
  fails, the others are planned.
- ``ray``: one Ray actor per worker, each holding a planner (Ray is an optional extra).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from hashi_plan.batch.request import BatchRequest
from hashi_plan.batch.result import BatchResult, lost
from hashi_plan.batch.worker import execute, run_in_worker, start_worker
from hashi_plan.planner import Planner

BACKENDS = ("inline", "process", "ray")


def run_inline(
    planner: Planner, requests: list[BatchRequest], *, verify: bool
) -> Iterator[BatchResult]:
    """Plan each request with ``planner``, in this process, in order."""
    for request in requests:
        yield execute(planner, request, verify=verify)


def run_processes(
    planner: Planner, requests: list[BatchRequest], *, workers: int, verify: bool
) -> Iterator[BatchResult]:
    """Plan the requests in a pool of ``workers`` processes, each with its own planner."""
    queue = list(reversed(requests))  # popped from the end: in index order
    suspects: set[int] = set()  # requests in flight when a worker died
    while queue:
        pool = ProcessPoolExecutor(
            workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=start_worker,
            initargs=(planner,),
        )
        try:
            yield from _drain(pool, queue, workers, verify, suspects)
        except BaseException:  # Ctrl-C, or the caller stopped iterating: stop the workers now
            stop_pool(pool)
            raise
        pool.shutdown(wait=True)


def _drain(
    pool: ProcessPoolExecutor,
    queue: list[BatchRequest],
    workers: int,
    verify: bool,
    suspects: set[int],
) -> Iterator[BatchResult]:
    """Feed ``pool`` from ``queue`` and yield each result, until the queue is empty or a
    worker dies. Then the requests in flight go back to the queue as suspects, each to be
    planned alone; a suspect whose worker dies while it is alone is the one that kills it,
    and fails."""
    running: dict[Future, BatchRequest] = {}
    while queue or running:
        while queue and _may_start(queue[-1], running, workers, suspects):
            request = queue.pop()
            running[pool.submit(run_in_worker, request, verify)] = request
        finished, _ = wait(running, return_when=FIRST_COMPLETED)
        if any(isinstance(f.exception(), BrokenProcessPool) for f in finished):
            break
        for future in finished:
            yield _result(future, running.pop(future))
    wait(running)  # a broken pool breaks every future it held
    alone = len(running) == 1
    for future, request in sorted(running.items(), key=lambda kv: -kv[1].index):
        if not isinstance(future.exception(), BrokenProcessPool):
            yield _result(future, request)
        elif alone:
            yield lost(request, "its worker process died while planning it, alone")
        else:
            suspects.add(request.index)
            queue.append(request)


def _may_start(
    request: BatchRequest, running: dict[Future, BatchRequest], workers: int, suspects: set[int]
) -> bool:
    """Whether ``request`` may start now: two per worker in flight, a suspect alone."""
    if any(other.index in suspects for other in running.values()):
        return False
    if request.index in suspects:
        return not running
    return len(running) < 2 * workers


def _result(future: Future, request: BatchRequest) -> BatchResult:
    """A finished future's result; one that could not travel (a request or a result that does
    not pickle) is that request's failure."""
    error = future.exception()
    if error is None:
        return future.result()
    if not isinstance(error, Exception):  # Ctrl-C in the worker
        raise error
    return lost(request, f"it could not be sent to or from its worker ({error})")


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop a pool at once: end the workers mid-solve (they ignore Ctrl-C: the parent stops
    them), drop what waits, and wait for the pool's manager thread to wind up.

    The wait matters at exit: Python 3.11's exit hook for process pools wakes each pool's
    manager thread through a pipe, unlocked, while that thread may be closing the same pipe,
    and the race printed ``OSError: [Errno 9] Bad file descriptor`` after a Ctrl-C (fixed in
    CPython 3.12.8 and 3.13.1, gh-125451). Once the thread has ended, its pipe is closed and
    marked so, and the hook leaves it alone."""
    for child in multiprocessing.active_children():
        child.terminate()
    for child in multiprocessing.active_children():
        child.join(timeout=5.0)
    # the workers are gone: the manager thread sees their sentinels, fails what was queued,
    # closes its pipes and ends; the shutdown joins it (a shutdown that does not wait lets go
    # of the thread, and nothing could join it after)
    pool.shutdown(wait=True, cancel_futures=True)
