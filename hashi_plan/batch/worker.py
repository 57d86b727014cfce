"""One request, planned by a persistent planner: what every backend's worker runs.

Each worker (a process of the pool, a Ray actor, the service's planning thread) holds one
:class:`~hashi_plan.planner.Planner`, so a request whose problem structure it has met before
costs one solve. Whatever the request does, the worker returns a
:class:`~hashi_plan.batch.result.BatchResult`: a refusal, a malformed request, a solver failure
and an error the planner should not have raised are results, not exceptions, so one request
never stops the others. Only Ctrl-C (``KeyboardInterrupt``) passes through.
"""

from __future__ import annotations

import dataclasses
import signal
import time

from hashi_plan.batch.request import BatchRequest
from hashi_plan.batch.result import BatchResult
from hashi_plan.errors import ConfigError, HashiPlanError, InputError, LimitError, PlanningError
from hashi_plan.plan.schema import Plan
from hashi_plan.planner import Planner
from hashi_plan.verify.simulate import verify_plan


def execute(planner: Planner, request: BatchRequest, *, verify: bool = False) -> BatchResult:
    """Plan ``request`` with ``planner`` (and verify the plan in MuJoCo if ``verify``)."""
    start = time.perf_counter()
    result = _outcome(planner, request, verify)
    timing = {"wall_s": time.perf_counter() - start}
    if result.plan is not None:
        timing["solve_s"] = float(result.plan.solver.get("solve_time_s", float("nan")))
    return dataclasses.replace(result, timing=timing)


def _outcome(planner: Planner, request: BatchRequest, verify: bool) -> BatchResult:
    known = {"index": request.index, "id": request.id, "request_sha256": request.digest}
    task = request.task
    if task is None:
        return BatchResult(status="invalid", reason=request.error, **known)
    known.update(kind=task.kind, item=task.item.name)
    try:
        plan = planner.plan(task.kind, task.item, task.options, **task.request)
    except PlanningError as err:
        # a solver that failed for no limit it could name did not refuse: it failed
        failed = err.limit is None and err.status is not None
        return BatchResult(
            status="failed" if failed else "refused",
            reason=str(err),
            limit=err.limit,
            needed=err.needed,
            allowed=err.allowed,
            solver={} if err.status is None else {"status": err.status},
            **known,
        )
    except LimitError as err:
        return BatchResult(
            status="refused", reason=str(err), limit=err.limit, needed=err.value, **known
        )
    except (InputError, ConfigError) as err:
        return BatchResult(status="invalid", reason=str(err), **known)
    except Exception as err:  # one request's bug must not stop the batch: it is its result
        kind = "" if isinstance(err, HashiPlanError) else f"{type(err).__name__}: "
        return BatchResult(status="failed", reason=f"{kind}{err}", **known)
    solver = {key: plan.solver.get(key) for key in ("status", "iterations")}
    if not verify:
        return BatchResult(status="planned", solver=solver, plan=plan, **known)
    return _verified(planner, plan, solver, known)


def _verified(planner: Planner, plan: Plan, solver: dict, known: dict) -> BatchResult:
    verdict = verify_plan(planner.robot, plan)
    if verdict.passed:
        return BatchResult(status="planned", solver=solver, verified=True, plan=plan, **known)
    reason = "MuJoCo verification failed: " + "; ".join(verdict.reasons)
    return BatchResult(
        status="failed", reason=reason, solver=solver, verified=False, plan=plan, **known
    )


# ---- a pool process's worker: one planner per process -------------------------------------

_PLANNER: list[Planner] = []


def start_worker(planner: Planner) -> None:
    """A pool process's initialiser: keep ``planner`` (unpickled here, so with nothing
    built) and leave Ctrl-C to the parent, which stops the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _PLANNER[:] = [planner]


def run_in_worker(request: BatchRequest, verify: bool) -> BatchResult:
    """:func:`execute` with this process's planner (:func:`start_worker`)."""
    return execute(_PLANNER[0], request, verify=verify)
