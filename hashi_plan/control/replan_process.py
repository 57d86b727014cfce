"""Re-plans in a process of their own, so the loop's bus period shares no interpreter with
them.

On a thread beside the loop a warm-started re-plan held the interpreter often enough to
push the loop's p99 from 2.0 to 24 ms per 10 ms period (the sushi roll's transport,
``benchmarks/bench_loop.py --beside-replans``); in a process of its own, on the machine's
other core, the p99 stays at 2.0 ms and the re-plan itself is faster (0.19 s median, against
0.26 s on the thread).

:class:`ReplanProcess` is the :class:`~concurrent.futures.Executor` a
:class:`~hashi_plan.control.replan.Replanner` submits to on hardware. Its worker holds a
planner of its own, rebuilt from the one it is given (a planner pickles as what rebuilds its
robot), and every job it runs gets that planner as its first argument in place of the one
submitted (which stays in this process). A stop (the run ended, or Ctrl-C) is relayed to
the worker's solver: the worker ignores SIGINT (a terminal's Ctrl-C reaches the whole
process group; its parent stops it), and a thread in it sets the solvers' stop flag
(:data:`~hashi_plan.primitives.core.interrupt.REQUESTED`) while :attr:`ReplanProcess.stop_flag`
is set, so its solver ends at its next iteration.
"""

from __future__ import annotations

import multiprocessing
import signal
import threading
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor

from hashi_plan.planner import Planner
from hashi_plan.primitives.core.interrupt import REQUESTED

#: The worker's planner (set in the worker process by :func:`_start_worker`).
_PLANNER: list[Planner] = []


class ReplanProcess(Executor):
    """One worker process with a planner of its own, for a replanner's solves.

    Args:
        planner: the planner whose robot (profile, folder, calibration) the worker rebuilds.
    """

    def __init__(self, planner: Planner) -> None:
        context = multiprocessing.get_context("spawn")  # no forked CasADi or threads
        #: Set while a solve in the worker is to stop (read by its relay thread).
        self.stop_flag = context.Event()
        self._pool = ProcessPoolExecutor(
            1, mp_context=context, initializer=_start_worker, initargs=(planner, self.stop_flag)
        )

    def submit(self, fn, planner, /, *args, **kwargs) -> Future:
        """Run ``fn(worker's planner, *args, **kwargs)`` in the worker; ``planner`` (the
        caller's) is not sent. ``fn`` and its arguments must pickle."""
        return self._pool.submit(_call, fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


def _start_worker(planner: Planner, stop_flag) -> None:
    """The worker's start: ignore Ctrl-C, keep the planner, relay stops to its solvers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _PLANNER.append(planner)
    threading.Thread(target=_relay, args=(stop_flag,), name="stop-relay", daemon=True).start()


def _relay(stop_flag) -> None:
    """Hold the solvers' stop flag set while ``stop_flag`` is (polled every millisecond once
    set: the parent clears it when the solve has stopped)."""
    while True:
        stop_flag.wait()
        REQUESTED.set()
        while stop_flag.is_set():
            time.sleep(0.001)
        REQUESTED.clear()


def _call(fn, *args, **kwargs):
    """``fn`` on the worker's planner."""
    return fn(_PLANNER[0], *args, **kwargs)
