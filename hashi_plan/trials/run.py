"""Many trials of one item and protocol: plan once from the belief, run every draw, count.

Trials run in a pool of processes (spawned, each with its own robot, the plan and its
stream), in the order of their draws; the results do not depend on the worker count (each
trial is its own simulation, its noise seeded by its draw).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import signal
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from hashi_plan.batch.backends import stop_pool
from hashi_plan.control.loop import squeeze_ceiling
from hashi_plan.control.replan import Replanner
from hashi_plan.errors import InputError
from hashi_plan.execute.stream import ServoStream, build_stream
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.planner import Planner
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.rack import Rack
from hashi_plan.trials.draws import TrialDraw, draw_trials, true_item
from hashi_plan.trials.trial import PROTOCOLS, TrialResult, run_trial

CONTROLLERS = ("open", "closed", "replan")


@dataclass(frozen=True)
class TrialsSummary:
    """The trials of one item, protocol and controller.

    Attributes:
        item, protocol, controller: what was tried.
        seed: the draws' seed.
        trials: each trial's result, in draw order.
        plan_squeeze: the plan's own peak normal force [N].
    """

    item: str
    protocol: str
    controller: str
    seed: int
    trials: tuple[TrialResult, ...]
    plan_squeeze: float

    def to_record(self) -> dict:
        """The summary as JSON (the issue's keys first, then the detail)."""
        trials = self.trials
        phases = Counter(t.dropped_phase for t in trials if not t.held)
        return {
            "item": self.item,
            "protocol": self.protocol,
            "controller": self.controller,
            "n": len(trials),
            "held": sum(t.held for t in trials),
            "dropped": sum(not t.held for t in trials),
            "damaged": sum(t.damaged for t in trials),
            "sensor_over": sum(t.sensor_over for t in trials),
            # of the draws any squeeze within the ceiling can hold, how many were held
            "holdable": sum(bool(t.holdable) for t in trials),
            "held_of_holdable": sum(t.held and bool(t.holdable) for t in trials),
            # the open loop computes nothing per period: no controller time to report
            "loop_ms_p50": _percentile(trials, 50),
            "loop_ms_p99": _percentile(trials, 99),
            "dropped_by_phase": dict(phases),
            "peak_squeeze_mean": float(np.mean([t.peak_squeeze for t in trials])),
            # the re-plans the loop asked for, and those it followed (replan only)
            "replans": sum(len(t.replans) for t in trials),
            "replans_followed": sum(r.applied is not None for t in trials for r in t.replans),
            "plan_squeeze": self.plan_squeeze,
            "seed": self.seed,
            "trials": [t.to_record() for t in trials],
        }


def _percentile(trials, q: float) -> float | None:
    times = [ms for t in trials for ms in t.loop_ms]
    return float(np.percentile(times, q)) if times else None


def run_trials(
    planner: Planner,
    item: Item,
    protocol: str,
    *,
    n: int,
    seed: int,
    controller: str = "open",
    workers: int = 1,
    progress: Callable[[int], None] | None = None,
    strategy: str = "pinch",
    rack: Rack | None = None,
) -> TrialsSummary:
    """Plan ``item`` for ``protocol`` from the belief and run ``n`` drawn trials.

    Args:
        strategy, rack: the grasp's (:class:`~hashi_plan.primitives.grasp.options.
            GraspOptions`): a strategy off a rack the item rests on.

    Raises:
        InputError: an unknown protocol or controller, bad ``n``, ``seed`` or ``workers``, or
            a lift with the loop closed (its estimator models sock contacts, not a shaft's)
            (before anything is planned).
        PlanningError: the belief's plan is refused.
    """
    if protocol not in PROTOCOLS:
        raise InputError(f"protocol {protocol!r}; valid: {sorted(PROTOCOLS)}")
    if controller not in CONTROLLERS:
        raise InputError(f"controller {controller!r}; valid: {list(CONTROLLERS)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be a whole number >= 1, got {workers!r}")
    options = dataclasses.replace(PROTOCOLS[protocol], strategy=strategy, rack=rack)
    if controller != "open" and strategy in ("lift", "auto"):
        raise InputError(
            f"the {controller} loop estimates each contact's force on a sock: a lift's shaft "
            "contact is not modelled in it, so its trials run open-loop only"
        )
    draws = draw_trials(n, seed)
    plan = planner.grasp(item, options)
    if strategy == "cradle":  # the belief's line, for the ceiling, the re-plans and holdable
        options = dataclasses.replace(options, line_height=plan.options["line_height"])
    stream = build_stream(planner.robot, plan, 100.0)
    ceiling = squeeze_ceiling(planner.robot, item, options)
    job = _Job(item, options, plan, stream, controller, ceiling)
    results = _run(planner, job, draws, workers, progress or (lambda _: None))
    results = [
        dataclasses.replace(r, holdable=holdable(planner, item, options, r.draw, ceiling))
        for r in results
    ]
    squeeze = max(
        float(np.max(np.sum(s.contact_force * s.contact_normal, axis=1))) for s in plan.sticks
    )
    return TrialsSummary(item.name, protocol, controller, seed, tuple(results), squeeze)


def holdable(
    planner: Planner, item: Item, options: GraspOptions, draw: TrialDraw, ceiling: float
) -> bool:
    """Whether a squeeze within ``ceiling`` [N] can hold the true item of ``draw`` through
    the loads of the grasp ``options`` plan: the feasibility query's least squeeze for it,
    its friction counted without a margin (the truth needs none). Where it rests (the draw's
    offset and turn) is not asked: this is what force alone can do."""
    truth = true_item(item, draw)
    verdict = planner.feasible(truth, dataclasses.replace(options, friction_margin=1.0))
    return bool(np.isfinite(verdict.least_squeeze) and verdict.least_squeeze <= ceiling)


@dataclass(frozen=True)
class _Job:
    """What every trial of a run shares: the belief's item, the protocol's options, the
    plan, its stream, the controller and its ceiling [N]."""

    item: Item
    options: GraspOptions
    plan: Plan
    stream: ServoStream
    controller: str
    ceiling: float

    def run(self, planner: Planner, draw: TrialDraw) -> TrialResult:
        replanner = None
        if self.controller == "replan":  # each trial its own, from the belief's plan
            replanner = Replanner(planner, self.item, self.options, self.plan)
        return run_trial(planner.robot, self.plan, self.stream, draw,
                         controller=self.controller, ceiling=self.ceiling,
                         replanner=replanner)  # fmt: skip


def _run(planner, job: _Job, draws, workers, progress) -> list[TrialResult]:
    if workers == 1:
        out = []
        for draw in draws:
            out.append(job.run(planner, draw))
            progress(1)
        return out
    pool = ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start,
        initargs=(planner, job),
    )
    try:
        out = []
        for result in pool.map(_trial, draws):
            out.append(result)
            progress(1)
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return out


_WORKER: list = []


def _start(planner: Planner, job: _Job) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the pool
    _WORKER[:] = [planner, job]


def _trial(draw: TrialDraw) -> TrialResult:
    planner, job = _WORKER
    return job.run(planner, draw)
