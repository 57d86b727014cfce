"""The planning service: JSON over HTTP on localhost, for callers that are not Python (a C++ or
ROS grasp planner).

Endpoints (every body JSON):

- ``GET /health``: ``{"status": "ok", "version", "profile", "queued", "served"}``, answered
  at once, even while a plan is being solved.
- ``POST /plan``: one request of a batch's form (:mod:`hashi_plan.batch.request`, schema
  ``hashi-request/1``); the answer is its result record (:mod:`hashi_plan.batch.result`) with
  the plan document under ``"plan_file"`` when it is planned. ``200`` for ``planned``,
  ``refused`` and ``failed``; ``400`` for a malformed request (``status`` ``invalid``, the
  ``reason`` naming the key). ``?plan=full`` includes the solver's warm-start vectors,
  ``?plan=none`` leaves the plan out (:data:`PLAN_DETAIL`).
- ``POST /feasible``: a grasp request; the answer is the feasibility query's verdict
  (:meth:`hashi_plan.planner.Planner.feasible`): ``feasible``, ``limit``, ``least_squeeze``,
  ``allowed_squeeze`` [N], ``reason``.

One planner serves every request, on one planning thread, so requests are queued and answered
in the order they came (the built problems are not safe from two threads at once); the HTTP
threads only read, parse and wait. The standard library's ``ThreadingHTTPServer`` carries it:
no web framework to install for a localhost service.
"""

from __future__ import annotations

import json
import math
import threading
from concurrent.futures import ThreadPoolExecutor
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlsplit

from hashi_plan import __version__
from hashi_plan.batch.request import BatchRequest, parse_line
from hashi_plan.batch.worker import execute
from hashi_plan.planner import Planner

#: The largest request body accepted [bytes]: a request is a few hundred bytes.
MAX_BODY = 1 << 20
#: What ``POST /plan?plan=...`` returns of a plan: ``lean`` (the default) the plan file
#: without the solver's warm-start vectors (:data:`WARM_START`, more than half its JSON:
#: only a later solve in the same process reads them), ``full`` all of it, ``none`` no plan.
PLAN_DETAIL = ("lean", "full", "none")
WARM_START = ("nlp_x", "nlp_lam_g")


class PlanningService:
    """A planner behind a queue: what the HTTP handlers hand their requests to.

    Args:
        planner: the planner every request is planned with.
    """

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="planner")
        self._lock = threading.Lock()
        self.queued = 0
        self.served = 0

    def plan(self, request: BatchRequest, detail: str = "lean") -> dict[str, Any]:
        """The result record of ``request``, with its plan document if planned (one of
        :data:`PLAN_DETAIL`)."""
        return self._queued(lambda r: self._plan(r, detail), request)

    def feasible(self, request: BatchRequest) -> dict[str, Any]:
        """The feasibility verdict of a grasp ``request``."""
        return self._queued(self._feasible, request)

    def health(self) -> dict[str, Any]:
        """The service's state."""
        with self._lock:
            queued, served = self.queued, self.served
        profile = self.planner.robot.profile
        return {
            "status": "ok",
            "version": __version__,
            "profile": profile,
            "queued": queued,
            "served": served,
        }

    def close(self) -> None:
        """Stop the planning thread once the requests it holds are answered."""
        self._thread.shutdown(wait=True, cancel_futures=True)

    def _queued(self, work, request: BatchRequest) -> dict[str, Any]:
        with self._lock:
            self.queued += 1
        try:
            return self._thread.submit(work, request).result()
        finally:
            with self._lock:
                self.queued -= 1
                self.served += 1

    def _plan(self, request: BatchRequest, detail: str) -> dict[str, Any]:
        result = execute(self.planner, request)
        record = result.to_record()
        if result.plan is not None and detail != "none":
            document = result.plan.to_dict()
            if detail == "lean":
                solver = document["solver"]
                document["solver"] = {k: v for k, v in solver.items() if k not in WARM_START}
            record["plan_file"] = document
        return record

    def _feasible(self, request: BatchRequest) -> dict[str, Any]:
        task = request.task
        if task is None:
            return {"index": request.index, "status": "invalid", "reason": request.error}
        if task.kind != "grasp":
            why = (
                f"request {request.index}: the feasibility query is a grasp's, not a {task.kind}'s"
            )
            return {"index": request.index, "status": "invalid", "reason": why}
        verdict = self.planner.feasible(task.item, task.options)
        return {
            "index": request.index,
            "status": "feasible" if verdict.feasible else "infeasible",
            "feasible": verdict.feasible,
            "limit": verdict.limit,
            "least_squeeze": _finite_or_none(verdict.least_squeeze),
            "allowed_squeeze": _finite_or_none(verdict.allowed_squeeze),
            "reason": verdict.reason,
        }


def make_server(service: PlanningService, host: str = "127.0.0.1", port: int = 8765):
    """An HTTP server of ``service`` bound to ``host:port`` (``port`` 0: a free one; the
    server's ``server_address`` says which). Serve it with ``serve_forever()``."""
    counter = iter(range(1, 1 << 62))
    count_lock = threading.Lock()

    class Handler(BaseHTTPRequestHandler):
        server_version = f"hashi-plan/{__version__}"

        def log_message(self, format: str, *args: Any) -> None:
            pass  # no line per request on stderr: the caller has the answers

        def do_GET(self) -> None:
            if self.path == "/health":
                self._answer(HTTPStatus.OK, service.health())
            else:
                self._answer(HTTPStatus.NOT_FOUND, _error(f"no such endpoint: GET {self.path}"))

        def do_POST(self) -> None:
            url = urlsplit(self.path)
            query = parse_qs(url.query)
            detail = query.get("plan", ["lean"])[-1]
            if url.path not in ("/plan", "/feasible"):
                self._answer(HTTPStatus.NOT_FOUND, _error(f"no such endpoint: POST {url.path}"))
                return
            if detail not in PLAN_DETAIL or set(query) - {"plan"}:
                why = f"query {url.query!r}: the one parameter is plan, one of {list(PLAN_DETAIL)}"
                self._answer(HTTPStatus.BAD_REQUEST, _error(why))
                return
            body = self._body()
            if body is None:
                return
            with count_lock:
                index = next(counter)
            request = parse_line(body, index, where="request")
            if url.path == "/plan":
                answer = service.plan(request, detail)
            else:
                answer = service.feasible(request)
            bad = answer.get("status") == "invalid"
            self._answer(HTTPStatus.BAD_REQUEST if bad else HTTPStatus.OK, answer)

        def _body(self) -> str | None:
            try:
                length = int(self.headers.get("Content-Length", ""))
            except ValueError:
                self._answer(HTTPStatus.LENGTH_REQUIRED, _error("a body needs its Content-Length"))
                return None
            if not 0 <= length <= MAX_BODY:
                status = HTTPStatus.REQUEST_ENTITY_TOO_LARGE
                self._answer(status, _error(f"body of {length} bytes; at most {MAX_BODY}"))
                return None
            raw = self.rfile.read(length)
            try:
                return raw.decode("utf-8")
            except UnicodeDecodeError:
                self._answer(HTTPStatus.BAD_REQUEST, _error("the body is not UTF-8 text"))
                return None

        def _answer(self, status: HTTPStatus, document: dict[str, Any]) -> None:
            data = json.dumps(document, allow_nan=False).encode()
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    server = ThreadingHTTPServer((host, port), Handler)
    server.daemon_threads = True
    return server


def _error(reason: str) -> dict[str, Any]:
    return {"status": "invalid", "reason": reason}


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None
