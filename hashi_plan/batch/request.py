"""A batch's requests: one JSON document per line, each a planning task.

Schema ``hashi-request/1``, the task file's form (:mod:`hashi_plan.tasks`) as JSON::

    {"kind": "grasp", "item": "grape",
     "pose": {"item_yaw": {"value": 90, "unit": "deg"}},
     "options": {"transport": true}, "id": "grape-90"}

- ``kind``: a primitive (:data:`~hashi_plan.primitives.registry.PRIMITIVES`);
- ``item``: a shipped item's name, an item file, or a table of the item file's form
  (:func:`~hashi_plan.items.item_from_doc`: ``{"base": "grape", "mass": {"value": 12,
  "unit": "g"}}`` is the grape 12 g heavy);
- ``pose``, ``options``, a grasp's ``container`` or ``rack`` and the primitive's own table
  (``roll``, ``flip``, ``push``) as in a task file: numbers in SI units, or
  ``{"value", "unit"}``;
- ``id``: the caller's name for it, returned with its result (optional); ``schema``
  (optional) and ``description``.

A line that is not such a document is not skipped: it becomes a request with an ``error``, and
its result is ``invalid``. Blank lines and lines starting with ``#`` are not requests; a
request's ``index`` is its line number (from 1), so a result names the line to look at.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hashi_plan.errors import ConfigError, HashiPlanError, InputError
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.registry import PRIMITIVES
from hashi_plan.tasks import FIXTURE_KEYS, Task, task_from_doc

SCHEMA = "hashi-request/1"

#: The keys a request may have beside the primitive's own table (a grasp's ``container`` or
#: ``rack`` table as in a task file, :data:`~hashi_plan.tasks.FIXTURE_KEYS`).
KEYS = ("schema", "kind", "item", "pose", "options", "id", "description", *FIXTURE_KEYS)


@dataclass(frozen=True)
class BatchRequest:
    """One request of a batch.

    Attributes:
        index: its line number in the requests file (from 1), or its position in the
            caller's list (from 1).
        digest: SHA-256 of the request's canonical JSON (of the line's text when it is not
            JSON): a re-run skips a request whose result has the same index and digest.
        task: what to plan; ``None`` when the request is malformed.
        id: the caller's name for it (``None`` if not given).
        error: why it is malformed (``None`` when it is not).
    """

    index: int
    digest: str
    task: Task | None
    id: str | None = None
    error: str | None = None


def parse_request(doc: Any, index: int, where: str = "request") -> BatchRequest:
    """A :class:`BatchRequest` from a parsed JSON document; a malformed one carries its
    ``error`` (one line naming the key and what it must be) rather than raising."""
    digest = _digest(json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str))
    place = f"{where} {index}"
    if not isinstance(doc, dict):
        return BatchRequest(index, digest, None, error=f"{place}: a request must be an object")
    ident = doc.get("id")
    if ident is not None and not isinstance(ident, str | int):
        return BatchRequest(index, digest, None, error=f"{place}: id must be a string")
    ident = None if ident is None else str(ident)
    try:
        task = _task(doc, place)
    except HashiPlanError as err:
        return BatchRequest(index, digest, None, ident, str(err))
    return BatchRequest(index, digest, task, ident)


def parse_line(line: str, index: int, where: str = "line") -> BatchRequest:
    """A :class:`BatchRequest` from one line of JSON text."""
    try:
        doc = json.loads(line)
    except (json.JSONDecodeError, RecursionError) as err:
        reason = f"{where} {index}: not JSON ({getattr(err, 'msg', 'nested too deeply')})"
        return BatchRequest(index, _digest(line.strip()), None, error=reason)
    return parse_request(doc, index, where)


def read_requests(path: str | Path) -> list[BatchRequest]:
    """Every request of a requests file (JSON lines), in order.

    Raises:
        InputError: the file cannot be read, or is not text.
    """
    source = Path(path)
    try:
        text = source.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"{source}: not UTF-8 text (byte {err.start})") from err
    except OSError as err:
        raise InputError(f"cannot read {source}: {err.strerror or err}") from err
    requests = []
    for index, line in enumerate(text.splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            requests.append(parse_line(line, index, where=f"{source.name} line"))
    return requests


def as_requests(requests: Any) -> list[BatchRequest]:
    """The caller's requests as :class:`BatchRequest` s: each a ``BatchRequest``, a
    :class:`~hashi_plan.tasks.Task`, or a request document (a dict); indices from 1."""
    out = []
    for index, request in enumerate(requests, start=1):
        if isinstance(request, BatchRequest):
            out.append(request)
        elif isinstance(request, Task):
            digest = _digest(repr((request.kind, request.item, request.options, request.request)))
            out.append(BatchRequest(index, digest, request, request.name or None))
        else:
            out.append(parse_request(request, index))
    return out


def _task(doc: dict[str, Any], place: str) -> Task:
    schema = doc.get("schema", SCHEMA)
    if schema != SCHEMA:
        raise ConfigError(f"{place}: schema is {schema!r}, expected {SCHEMA!r}")
    tables = [name for name, spec in PRIMITIVES.items() if spec.options is not GraspOptions]
    kind = doc.get("kind")
    unknown = sorted(set(doc) - set(KEYS) - ({kind} if kind in tables else set()))
    if unknown:
        raise ConfigError(f"{place}: unknown keys {unknown}; valid: {[*KEYS, *tables]}")
    return task_from_doc(doc, place)


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()
