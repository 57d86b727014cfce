"""Batch planning for higher-level planners and data generation: many requests, each worker
with one persistent planner, results streamed into a resumable folder.

- :mod:`~hashi_plan.batch.request`: the requests (JSON lines, schema ``hashi-request/1``);
- :mod:`~hashi_plan.batch.result`: a request's result and its JSON record;
- :mod:`~hashi_plan.batch.worker`: one request planned, whatever happens to it;
- :mod:`~hashi_plan.batch.backends`, :mod:`~hashi_plan.batch.ray_backend`: where they run;
- :mod:`~hashi_plan.batch.store`: the results folder, and what a re-run skips;
- :mod:`~hashi_plan.batch.run`: :func:`plan_many` and :func:`stream_plans`.
"""

from hashi_plan.batch.request import BatchRequest, parse_line, parse_request, read_requests
from hashi_plan.batch.result import STATUSES, BatchResult
from hashi_plan.batch.run import plan_many, stream_plans
from hashi_plan.batch.store import ResultStore

__all__ = [
    "STATUSES",
    "BatchRequest",
    "BatchResult",
    "ResultStore",
    "parse_line",
    "parse_request",
    "plan_many",
    "read_requests",
    "stream_plans",
]
