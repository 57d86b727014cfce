"""A batch's results folder: the records as they finish, the plan files, and what a re-run skips.

Layout::

    results/
        results.jsonl          one record per finished request, in the order they finished
        plans/000003.json      the plan of the request on line 3 (schema hashi-plan/1)

A plan file is written whole (:meth:`~hashi_plan.plan.Plan.save`) before its record, and
each record is one line appended and flushed to the disk, so a batch stopped at any instant
(Ctrl-C, a kill, a power cut) leaves every record it wrote pointing at a whole plan; a line it
was writing when it stopped is ignored on the next run and its request planned again. A
re-run skips each request whose record has its index and its digest (the same request on the
same line) and, if planned, whose plan file is still there.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import IO

from hashi_plan.batch.request import BatchRequest
from hashi_plan.batch.result import BatchResult
from hashi_plan.errors import InputError

RECORDS = "results.jsonl"
PLANS = "plans"


class ResultStore:
    """The results folder of a batch (see the module docstring).

    Args:
        folder: the folder; made if missing.

    Raises:
        InputError: ``folder`` is a file, or cannot be made.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and not self.folder.is_dir():
            raise InputError(f"results folder {self.folder} is a file")
        try:
            (self.folder / PLANS).mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise InputError(f"cannot make results folder {self.folder}: {err.strerror}") from err
        self._stream: IO[str] | None = None

    @property
    def records_path(self) -> Path:
        """The records file, ``results.jsonl``."""
        return self.folder / RECORDS

    def done(self) -> dict[int, BatchResult]:
        """The results already recorded, by request index (the last record of each index):
        lines that are not whole records are left out."""
        if not self.records_path.is_file():
            return {}
        results: dict[int, BatchResult] = {}
        for line in self.records_path.read_text(encoding="utf-8").splitlines():
            try:
                result = BatchResult.from_record(json.loads(line))
            except (ValueError, KeyError, TypeError):
                continue  # a line cut short by a stop, or not ours
            results[result.index] = result
        return results

    def pending(self, requests: list[BatchRequest]) -> tuple[list[BatchRequest], list[BatchResult]]:
        """The requests a run still has to plan, and the recorded results of the others."""
        done = self.done()
        todo, kept = [], []
        for request in requests:
            result = done.get(request.index)
            if (
                result is not None
                and result.request_sha256 == request.digest
                and self._whole(result)
            ):
                kept.append(result)
            else:
                todo.append(request)
        return todo, kept

    def write(self, result: BatchResult) -> BatchResult:
        """Record ``result`` (its plan file first); returns it with its ``plan_path``."""
        if result.plan is not None:
            relative = f"{PLANS}/{result.index:06d}.json"
            result.plan.save(self.folder / relative)
            result = dataclasses.replace(result, plan_path=relative)
        stream = self._open()
        stream.write(json.dumps(result.to_record()) + "\n")
        stream.flush()
        os.fsync(stream.fileno())
        return result

    def close(self) -> None:
        """Close the records file."""
        if self._stream is not None:
            self._stream.close()
            self._stream = None

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open(self) -> IO[str]:
        if self._stream is None:
            path = self.records_path
            cut = path.is_file() and path.stat().st_size > 0 and not _ends_with_newline(path)
            self._stream = path.open("a", encoding="utf-8")
            if cut:  # the last run stopped inside a line: start on a fresh one
                self._stream.write("\n")
        return self._stream

    def _whole(self, result: BatchResult | None) -> bool:
        return result is not None and (
            result.status != "planned"
            or (result.plan_path is not None and (self.folder / result.plan_path).is_file())
        )


def _ends_with_newline(path: Path) -> bool:
    with path.open("rb") as stream:
        stream.seek(-1, os.SEEK_END)
        return stream.read(1) == b"\n"
