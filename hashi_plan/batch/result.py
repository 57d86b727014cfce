"""A batch request's result, and the JSON line it is written as.

One record per request, keys::

    {"index": 3, "id": "grape-90", "status": "planned", "kind": "grasp", "item": "grape",
     "reason": "...", "limit": null, "needed": null, "allowed": null,
     "solver": {"status": "Solve_Succeeded", "iterations": 41},
     "verified": null, "plan": "plans/000003.json", "request_sha256": "...",
     "timing": {"wall_s": 0.21, "solve_s": 0.12}}

``status`` is one of :data:`STATUSES`: ``planned`` (a plan that passed its re-check, and
MuJoCo's verification when asked for), ``refused`` (no plan satisfies the limits: ``limit``
names the binding one, ``needed`` and ``allowed`` its figures in SI units), ``invalid`` (a
malformed request: ``reason`` says which key and what it must be) or ``failed`` (the solver
failed, the verification failed, or the planner raised what it should not have: ``reason``).
Everything but ``timing`` depends on the request alone: the same requests give the same
records whatever the worker count, the backend or the order they finish in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from hashi_plan.batch.request import BatchRequest
from hashi_plan.plan.schema import Plan

STATUSES = ("planned", "refused", "invalid", "failed")


@dataclass(frozen=True)
class BatchResult:
    """What became of one request.

    Attributes:
        index: the request's index (its line number in the requests file).
        status: one of :data:`STATUSES`.
        id: the request's ``id``, if it gave one.
        kind: the primitive (``None`` for an invalid request).
        item: the item's name (``None`` for an invalid request).
        reason: one line saying why, when not planned (the verification's verdict when it ran).
        limit: a refusal's binding limit, e.g. ``"sensor torque"``.
        needed: what the request needs of that limit's quantity [SI].
        allowed: what the limit allows [SI].
        solver: the solver's ``status`` and ``iterations``, when it ran.
        verified: whether MuJoCo's verification passed (``None`` when not asked for).
        request_sha256: the request's digest (:class:`~hashi_plan.batch.request.BatchRequest`).
        timing: ``wall_s``, the request's time in its worker [s], and ``solve_s``, the
            solver's (:attr:`hashi_plan.plan.Plan.solver`'s ``solve_time_s``) [s].
        plan: the plan, when planned (and when verification failed, for a look at it);
            not part of the record.
        plan_path: where the plan file was written, relative to the results folder.
    """

    index: int
    status: str
    id: str | None = None
    kind: str | None = None
    item: str | None = None
    reason: str | None = None
    limit: str | None = None
    needed: float | None = None
    allowed: float | None = None
    solver: dict[str, Any] = field(default_factory=dict)
    verified: bool | None = None
    request_sha256: str = ""
    timing: dict[str, float] = field(default_factory=dict)
    plan: Plan | None = field(default=None, repr=False, compare=False)
    plan_path: str | None = None

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status {self.status!r}; valid: {STATUSES}")

    def to_record(self) -> dict[str, Any]:
        """The JSON record of this result (see the module docstring)."""
        return {
            "index": self.index,
            "id": self.id,
            "status": self.status,
            "kind": self.kind,
            "item": self.item,
            "reason": self.reason,
            "limit": self.limit,
            "needed": _json_number(self.needed),
            "allowed": _json_number(self.allowed),
            "solver": dict(self.solver),
            "verified": self.verified,
            "plan": self.plan_path,
            "request_sha256": self.request_sha256,
            "timing": {name: _json_number(value) for name, value in self.timing.items()},
        }

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> BatchResult:
        """The result a record describes (without its plan).

        Raises:
            KeyError, TypeError, ValueError: not a record of this form.
        """
        names = ("id", "kind", "item", "reason", "limit", "needed", "allowed", "verified")
        return cls(
            index=int(record["index"]),
            status=str(record["status"]),
            solver=dict(record.get("solver") or {}),
            request_sha256=str(record["request_sha256"]),
            timing=dict(record.get("timing") or {}),
            plan_path=record.get("plan"),
            **{name: record.get(name) for name in names},
        )


def _json_number(value: float | None) -> float | None:
    """``value``, or ``None`` for a missing or non-finite one (JSON has no NaN)."""
    return None if value is None or not math.isfinite(value) else float(value)


def lost(request: BatchRequest, reason: str) -> BatchResult:
    """The ``failed`` result of a request whose worker died planning it."""
    task = request.task
    return BatchResult(
        index=request.index,
        status="failed",
        id=request.id,
        kind=None if task is None else task.kind,
        item=None if task is None else task.item.name,
        reason=reason,
        request_sha256=request.digest,
    )
