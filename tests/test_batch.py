"""Batch planning: the requests' parsing, one result per request whatever becomes of it, the
same records and plans whatever the backend and worker count, resume after a stop, and
Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from batch_planners import MisbehavingPlanner
from conftest import interruptible

from hashi_plan.batch import (
    BatchResult,
    ResultStore,
    parse_line,
    parse_request,
    plan_many,
    read_requests,
    stream_plans,
)
from hashi_plan.errors import InputError
from hashi_plan.items import load_item
from hashi_plan.planner import Planner

#: One request of each outcome: planned (three: a shipped item, turned, a variation),
#: refused, invalid (two) and failed (the solver cut short).
LINES = [
    '{"kind": "grasp", "item": "grape", "id": "grape"}',
    '{"kind": "grasp", "item": "sushi_roll", "pose": {"item_yaw": {"value": 90, "unit": "deg"}}}',
    '{"kind": "grasp", "item": "raw_scallop"}',
    "not json",
    '{"kind": "grasp", "item": {"base": "grape", "mass": {"value": 12, "unit": "g"}}}',
    '{"kind": "grasp", "item": "grape", "options": {"max_iterations": 2}}',
    '{"kind": "grasp", "item": "grape", "optoins": {}}',
]
EXPECTED = ["planned", "planned", "refused", "invalid", "planned", "failed", "invalid"]


@pytest.fixture(scope="module")
def requests_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("batch") / "requests.jsonl"
    path.write_text("# the batch tests' requests\n\n" + "\n".join(LINES) + "\n")
    return path


@pytest.fixture(scope="module")
def planner(paper_robot) -> Planner:
    return Planner(paper_robot)


@pytest.fixture(scope="module")
def inline(planner, requests_file) -> list[BatchResult]:
    """The batch planned in this process: the reference the other backends must match."""
    return plan_many(read_requests(requests_file), backend="inline", planner=planner)


def content(result: BatchResult) -> dict:
    """A result's record without what depends on the machine: its timing."""
    record = result.to_record()
    record.pop("timing")
    return record


def plan_content(plan) -> dict:
    """A plan's document without its solve's wall time."""
    doc = plan.to_dict()
    doc["solver"] = {k: v for k, v in doc["solver"].items() if k != "solve_time_s"}
    return doc


# ---- the requests -------------------------------------------------------------------------


def test_a_request_file_is_read_line_by_line_numbered_as_in_an_editor(requests_file):
    requests = read_requests(requests_file)
    # two header lines (a comment, a blank) are not requests; the rest keep their line numbers
    assert [r.index for r in requests] == list(range(3, 3 + len(LINES)))
    assert requests[0].id == "grape"
    assert requests[3].task is None and "line 6: not JSON" in requests[3].error


@pytest.mark.parametrize(
    ("doc", "named"),
    [
        ([1, 2], "must be an object"),
        ({"kind": "grab", "item": "grape"}, "kind 'grab'"),
        ({"kind": "grasp", "item": 3}, "item must name an item"),
        ({"kind": "grasp", "item": "grape", "pose": 3}, "[pose] must be a table"),
        ({"kind": "grasp", "item": "grape", "options": {"lift": "high"}}, "lift = 'high'"),
        ({"kind": "grasp", "item": "grape", "options": {"lifts": 0.1}}, "unknown option 'lifts'"),
        ({"kind": "roll", "item": "grape", "roll": {"angle": 0.2}}, "needs [roll] axis"),
        ({"kind": "grasp", "item": {"base": "grape", "mas": 1}}, "unknown item keys ['mas']"),
        ({"kind": "grasp", "item": "grape", "schema": "hashi-request/0"}, "schema is"),
        ({"kind": "grasp", "item": "grape", "id": [1]}, "id must be a string"),
    ],
)
def test_a_malformed_request_says_which_key_and_what_it_must_be(doc, named):
    request = parse_request(doc, 7, where="line")
    assert request.task is None
    assert request.error.startswith("line 7: ") and named in request.error


def test_an_item_table_is_its_base_item_with_the_quantities_it_gives():
    request = parse_line(
        '{"kind": "grasp", "item": {"base": "grape", "mass": {"value": 12, "unit": "g"}}}', 1
    )
    grape = load_item("grape")
    assert request.task.item.mass == pytest.approx(0.012, rel=1e-15)
    assert request.task.item.friction == grape.friction
    assert request.task.item.dimensions == grape.dimensions
    assert request.task.item.inertia[0] == pytest.approx(grape.inertia[0] * 12 / 9, rel=1e-12)


def test_the_digest_follows_the_request_not_its_spelling():
    a = parse_line('{"kind": "grasp", "item": "grape"}', 1)
    b = parse_line('{ "item":"grape",  "kind":"grasp" }', 2)
    c = parse_line('{"kind": "grasp", "item": "sushi_roll"}', 1)
    assert a.digest == b.digest != c.digest


def test_bad_batch_options_are_refused_before_anything_is_planned(requests_file):
    requests = read_requests(requests_file)
    for options, named in (
        ({"workers": 0}, "workers must be"),
        ({"workers": 1.5}, "workers must be"),
        ({"backend": "threads"}, "backend 'threads'"),
        ({"backend": "inline", "workers": 2}, "one worker"),
        ({"ray_address": "auto"}, "needs backend 'ray'"),
    ):
        with pytest.raises(InputError, match=named):
            stream_plans(requests, **options)


# ---- one result per request ----------------------------------------------------------------


def test_every_request_has_one_result_of_the_outcome_it_deserves(inline, planner):
    assert [r.status for r in inline] == EXPECTED
    scallop = inline[2]
    assert scallop.limit == "sensor torque" and scallop.needed > scallop.allowed
    assert "Maximum_Iterations_Exceeded" in inline[5].reason
    # a batch's plan is the library's: the same solve
    direct = planner.grasp("grape")
    assert plan_content(inline[0].plan) == plan_content(direct)


@pytest.mark.slow
def test_a_request_that_kills_its_worker_or_raises_fails_alone(paper_robot):
    lines = [
        '{"kind": "grasp", "item": "grape"}',
        '{"kind": "grasp", "item": {"base": "grape", "name": "crash"}}',
        '{"kind": "grasp", "item": {"base": "grape", "name": "bug"}}',
        '{"kind": "grasp", "item": "sushi_roll"}',
    ]
    requests = [parse_line(line, i) for i, line in enumerate(lines, start=1)]
    results = plan_many(requests, workers=2, planner=MisbehavingPlanner(paper_robot))
    assert [r.status for r in results] == ["planned", "failed", "failed", "planned"]
    assert "worker process died" in results[1].reason
    assert results[2].reason == "RuntimeError: a bug in the planner"


# ---- the same whatever the backend -----------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_a_pool_of_processes_gives_the_inline_records_and_plans(
    inline, planner, requests_file, workers
):
    pooled = plan_many(read_requests(requests_file), workers=workers, planner=planner)
    assert [content(r) for r in pooled] == [content(r) for r in inline]
    for ours, theirs in zip(pooled, inline, strict=True):
        if ours.plan is not None:
            assert plan_content(ours.plan) == plan_content(theirs.plan)


@pytest.mark.slow
def test_ray_actors_give_the_inline_records_and_plans(inline, planner, requests_file):
    if os.environ.get("HASHI_PLAN_REQUIRE_RAY") != "1":
        pytest.importorskip("ray")
    rayed = plan_many(read_requests(requests_file), workers=2, backend="ray", planner=planner)
    assert [content(r) for r in rayed] == [content(r) for r in inline]
    for ours, theirs in zip(rayed, inline, strict=True):
        if ours.plan is not None:
            assert plan_content(ours.plan) == plan_content(theirs.plan)


# ---- the results folder, and resuming ---------------------------------------------------------


def test_a_rerun_plans_only_what_the_last_run_did_not_record(planner, requests_file, tmp_path):
    out = tmp_path / "results"
    requests = read_requests(requests_file)
    first = plan_many(requests, backend="inline", planner=planner, out=out)
    records = (out / "results.jsonl").read_text().splitlines()
    assert len(records) == len(LINES)
    by_index = {json.loads(line)["index"]: line for line in records}
    # a stop in the middle of the fourth record, a plan file lost, and line 7 edited
    kept = [by_index[i] for i in (3, 4, 5)]
    (out / "results.jsonl").write_text("\n".join(kept) + "\n" + by_index[6][:40])
    (out / json.loads(by_index[3])["plan"]).unlink()
    edited = [
        *requests[:4],
        parse_line(
            '{"kind": "grasp", "item": {"base": "grape", "mass": {"value": 13, "unit": "g"}}}', 7
        ),
        *requests[5:],
    ]
    fresh = list(stream_plans(edited, backend="inline", planner=planner, out=out))
    assert sorted(r.index for r in fresh) == [3, 6, 7, 8, 9]
    done = ResultStore(out).done()
    assert sorted(done) == [r.index for r in edited]
    for result in first:
        if result.index != 7:
            assert content(done[result.index]) == content(result)
    assert done[7].status == "planned" and done[7].request_sha256 == edited[4].digest
    for result in done.values():
        if result.status == "planned":
            assert (out / result.plan_path).is_file()
    # and a third run finds nothing to do
    assert list(stream_plans(edited, backend="inline", planner=planner, out=out)) == []


# ---- the command line, and Ctrl-C ----------------------------------------------------------


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry.name))
    return out


def _gone(pid: int, within: float = 10.0) -> bool:
    """Whether process ``pid`` ends (or is a zombie) within ``within`` seconds (the pool's
    resource tracker ends once it sees its parent's pipe close)."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return True
        if state == "Z":
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow
def test_ctrl_c_stops_the_batch_and_its_workers_and_a_rerun_finishes_it(tmp_path):
    requests = tmp_path / "requests.jsonl"
    items = ["grape", "sushi_roll", "cooked_scallop", "shrimp_medium"] * 4
    requests.write_text("".join(f'{{"kind": "grasp", "item": "{i}"}}\n' for i in items))
    out = tmp_path / "results"
    command = ["hashi-plan", "batch", str(requests), "-o", str(out), "--workers", "2"]
    process = interruptible(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    records = out / "results.jsonl"
    deadline = time.monotonic() + 120.0
    while not (records.is_file() and records.read_text().count("\n") >= 1):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no record in 120 s"
        time.sleep(0.05)
    workers = _children(process.pid)
    os.killpg(process.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr.decode()
    assert stderr.decode().strip().splitlines()[-1].startswith("hashi-plan batch: interrupted")
    assert workers and all(_gone(pid) for pid in workers)
    written = records.read_text().splitlines()
    assert 1 <= len(written) < len(items)
    assert all(json.loads(line)["status"] == "planned" for line in written)
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(written)} recorded before" in rerun.stdout
    done = ResultStore(out).done()
    assert sorted(done) == list(range(1, len(items) + 1))


@pytest.mark.slow
def test_the_cli_writes_the_records_and_a_table(requests_file, tmp_path):
    out = tmp_path / "results"
    command = [sys.executable, "-m", "hashi_plan", "batch", str(requests_file), "-o", str(out)]
    first = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert first.returncode == 1, first.stderr  # one request failed: its solver was cut short
    assert "failed        1" in first.stdout and "sensor torque 1" in first.stdout
    assert "line 8 failed: no grasp of grape" in first.stdout
    statuses = sorted(json.loads(line)["status"] for line in (out / "results.jsonl").open())
    assert statuses == sorted(EXPECTED)
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert f"0 done now, {len(LINES)} recorded before" in again.stdout


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["missing.jsonl", "-o", "out"], "cannot read missing.jsonl"),
        (["requests.jsonl", "-o", "out", "--workers", "0"], "--workers must be at least 1"),
        (["empty.jsonl", "-o", "out"], "no requests"),
        (["requests.jsonl", "-o", "afile"], "is a file"),
    ],
)
def test_bad_cli_input_is_one_line_and_status_2(tmp_path, arguments, message):
    (tmp_path / "requests.jsonl").write_text(LINES[0] + "\n")
    (tmp_path / "empty.jsonl").write_text("# nothing\n")
    (tmp_path / "afile").write_text("")
    result = subprocess.run(
        [sys.executable, "-m", "hashi_plan", "batch", *arguments],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and message in result.stderr


def test_a_plan_of_the_batch_is_a_plan_file_that_rechecks(planner, inline, tmp_path):
    from hashi_plan.plan import load_plan
    from hashi_plan.plan.check import check_plan

    store = ResultStore(tmp_path)
    written = store.write(inline[0])
    store.close()
    plan = load_plan(tmp_path / written.plan_path)
    assert check_plan(plan) == []
    assert np.array_equal(plan.sticks[0].ticks, inline[0].plan.sticks[0].ticks)


def test_an_item_travels_to_a_worker_whole():
    import pickle

    grape = load_item("grape")
    travelled = pickle.loads(pickle.dumps(grape))
    assert travelled == grape and dict(travelled.sources) == dict(grape.sources)
    with pytest.raises(TypeError):  # still read-only after the trip
        travelled.sources["mass"] = "changed"
