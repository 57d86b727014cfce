"""The planning service: ``hashi-plan serve`` running in its own process, asked by a real HTTP
client (the standard library's ``http.client``) as a C++ or ROS caller would."""

from __future__ import annotations

import http.client
import json
import selectors
import signal
import subprocess
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from conftest import interruptible

from hashi_plan.batch import parse_request
from hashi_plan.batch.worker import execute
from hashi_plan.plan.schema import plan_from_dict
from hashi_plan.planner import Planner


@pytest.fixture(scope="module")
def server():
    """``hashi-plan serve --port 0`` until the module ends: yields (process, port)."""
    process = interruptible(
        ["hashi-plan", "serve", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with selectors.DefaultSelector() as selector:
            selector.register(process.stdout, selectors.EVENT_READ)
            assert selector.select(timeout=120.0), "the server printed nothing in 120 s"
        line = process.stdout.readline()
        assert line.startswith("serving on http://127.0.0.1:"), line
        yield process, int(line.split()[2].rsplit(":", 1)[1])
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            process.wait(timeout=60)


@pytest.fixture(scope="module")
def planner(paper_robot) -> Planner:
    return Planner(paper_robot)


def ask(port: int, method: str, path: str, body: bytes | None = None, headers=None):
    """One request to the server: (HTTP status, the decoded JSON answer)."""
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
    try:
        connection.request(method, path, body=body, headers=headers or {})
        response = connection.getresponse()
        return response.status, json.loads(response.read())
    finally:
        connection.close()


def post(port: int, path: str, document) -> tuple[int, dict]:
    return ask(port, "POST", path, json.dumps(document).encode())


def test_health_answers_with_the_robot_it_plans_for(server):
    _, port = server
    status, answer = ask(port, "GET", "/health")
    assert status == 200
    assert answer["status"] == "ok" and answer["profile"] == "paper"


def test_a_grasp_is_the_librarys_record_and_plan(server, planner):
    _, port = server
    request = {"kind": "grasp", "item": "grape", "id": "g1"}
    status, answer = post(port, "/plan", request)
    assert status == 200, answer
    direct = execute(planner, parse_request(request, answer["index"]))
    expected = direct.to_record()
    for record in (answer, expected):
        record.pop("timing")
    plan_doc = answer.pop("plan_file")
    assert answer == expected
    served = plan_from_dict(plan_doc)
    for ours, theirs in zip(served.sticks, direct.plan.sticks, strict=True):
        assert np.array_equal(ours.ticks, theirs.ticks)
        np.testing.assert_array_equal(ours.joints, theirs.joints)


def test_the_plan_comes_lean_full_or_not_at_all(server):
    _, port = server
    request = json.dumps({"kind": "grasp", "item": "sushi_roll"}).encode()
    _, lean = ask(port, "POST", "/plan", request)
    _, full = ask(port, "POST", "/plan?plan=full", request)
    _, none = ask(port, "POST", "/plan?plan=none", request)
    assert "nlp_x" not in lean["plan_file"]["solver"]
    assert len(full["plan_file"]["solver"]["nlp_x"]) > 0
    assert "plan_file" not in none and none["status"] == "planned"
    stripped = {
        k: v for k, v in full["plan_file"]["solver"].items() if k not in ("nlp_x", "nlp_lam_g")
    }
    assert {k: v for k, v in stripped.items() if k != "solve_time_s"} == {
        k: v for k, v in lean["plan_file"]["solver"].items() if k != "solve_time_s"
    }
    status, answer = ask(port, "POST", "/plan?plan=most", request)
    assert status == 400 and "one of ['lean', 'full', 'none']" in answer["reason"]


def test_a_refusal_names_its_limit_and_the_feasibility_query_agrees(server, planner):
    _, port = server
    request = {"kind": "grasp", "item": "raw_scallop"}
    status, answer = post(port, "/plan", request)
    assert status == 200 and answer["status"] == "refused"
    assert answer["limit"] == "sensor torque" and answer["needed"] > answer["allowed"]
    status, verdict = post(port, "/feasible", request)
    expected = planner.feasible("raw_scallop")
    assert status == 200
    assert verdict["feasible"] is False and verdict["limit"] == expected.limit
    assert verdict["least_squeeze"] == expected.least_squeeze
    assert verdict["allowed_squeeze"] == expected.allowed_squeeze


@pytest.mark.parametrize(
    ("body", "named"),
    [
        (b"{not json", "not JSON"),
        (b'{"kind": "grasp", "item": "grap"}', "unknown item 'grap'"),
        (b'{"kind": "grasp", "item": "grape", "options": {"lift": -1}}', "lift must be positive"),
        (b'{"kind": "grasp"}', "item must name an item"),
        (b"\xff\xfe", "not UTF-8"),
    ],
)
def test_a_malformed_request_is_a_400_that_says_why(server, body, named):
    _, port = server
    status, answer = ask(port, "POST", "/plan", body)
    assert status == 400
    assert answer["status"] == "invalid" and named in answer["reason"]


def test_unknown_endpoints_and_bodies_without_length_are_refused(server):
    _, port = server
    assert ask(port, "GET", "/plan")[0] == 404
    assert ask(port, "POST", "/health", b"{}")[0] == 404
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    connection.putrequest("POST", "/plan")
    connection.endheaders()  # no Content-Length
    response = connection.getresponse()
    assert response.status == 411 and "Content-Length" in json.loads(response.read())["reason"]
    connection.close()
    status, answer = post(port, "/feasible", {"kind": "flip", "item": "sushi_roll"})
    assert status == 400 and "grasp's, not a flip's" in answer["reason"]


def test_requests_at_once_are_queued_and_each_gets_its_own_answer(server):
    _, port = server
    items = ["grape", "sushi_roll", "raw_scallop", "cooked_scallop", "grape", "raw_scallop"]
    with ThreadPoolExecutor(len(items)) as callers:
        answers = list(
            callers.map(lambda name: post(port, "/plan", {"kind": "grasp", "item": name}), items)
        )
    assert [answer["item"] for _, answer in answers] == items
    assert [answer["status"] for _, answer in answers] == [
        "planned",
        "planned",
        "refused",
        "planned",
        "planned",
        "refused",
    ]
    indices = [answer["index"] for _, answer in answers]
    assert len(set(indices)) == len(items)  # each request its own number
    _, health = ask(port, "GET", "/health")
    assert health["queued"] == 0 and health["served"] >= len(items)


@pytest.mark.slow
def test_ctrl_c_stops_the_server_with_one_line(server):
    process, port = server
    assert ask(port, "GET", "/health")[0] == 200
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert stderr.strip() == "hashi-plan serve: stopped (Ctrl-C)"
