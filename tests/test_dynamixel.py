"""The Dynamixel backend: the real dynamixel_sdk against the emulator on a pseudo-terminal."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hashi_plan.errors import InputError
from hashi_plan.execute import XC330Emulator, build_stream
from hashi_plan.execute.dynamixel import (
    BusError,
    DynamixelOptions,
    bus_rate_limit,
    execute_stream,
)
from hashi_plan.items import load_item
from hashi_plan.ocp.solve import plan_grasp

FAST = DynamixelOptions(baud=1_000_000)  # the XC330 runs up to 4 Mbps; 57 600 is too slow


@pytest.fixture(scope="module")
def stream(paper_robot):
    return build_stream(paper_robot, plan_grasp(paper_robot, load_item("grape")))


@pytest.fixture
def layout(paper_robot):
    return {s.id: s.model for s in paper_robot.servos.servos}


def test_a_full_plan_runs_and_the_servos_follow(paper_robot, stream, layout):
    with XC330Emulator(layout) as emulator:
        report = execute_stream(paper_robot, stream, emulator.port, FAST)
        deadline = time.monotonic() + 2.0  # the last step takes up to one period to finish
        while time.monotonic() < deadline:
            final = [emulator.servos[i].get("present_position") for i in stream.ids]
            if final == stream.goal[-1].tolist():
                break
            time.sleep(0.01)
    assert report.completed and report.fault is None and report.sent == len(stream.t)
    assert np.max(report.tracking_error) <= 5
    np.testing.assert_array_equal(final, stream.goal[-1])
    np.testing.assert_allclose(report.present[-1], stream.goal[-1], atol=5)


@pytest.mark.parametrize(
    ("fault", "servo", "message"),
    [
        ("silent", 2, "no valid answer"),
        ("crc", 6, "no valid answer"),
        ("hardware", 4, "hardware error"),
        ("stall", 3, "tracking error"),
    ],
)
def test_each_fault_stops_the_stream_at_its_sample(
    paper_robot, stream, layout, fault, servo, message
):
    at = 20  # during the approach, when the yaw horns move
    # Only the stall needs a tight tracking threshold (the stalled yaw horn falls ~40 ticks
    # behind over the approach); the others keep the default, so load on the machine running
    # the test cannot trip a tracking fault before the injected one.
    tracking = 12 if fault == "stall" else DynamixelOptions().tracking_error
    options = DynamixelOptions(baud=1_000_000, tracking_error=tracking, on_fault="release")
    with XC330Emulator(layout) as emulator:
        emulator.inject(servo, fault, after_sync_writes=at)
        report = execute_stream(paper_robot, stream, emulator.port, options)
        goals = {i: emulator.servos[i].get("goal_position") for i in stream.ids}
        torque = {i: emulator.servos[i].get("torque_enable") for i in stream.ids}
        writes = emulator.sync_writes
    assert not report.completed and message in report.fault
    assert report.fault_sample is not None and at - 1 <= report.fault_sample < len(stream.t) - 1
    # nothing after the fault was sent: the last goal is the fault sample's, and no more writes
    assert writes == report.sent <= report.fault_sample + 1
    for j, servo_id in enumerate(stream.ids):
        if servo_id != servo or fault in ("hardware", "stall"):
            assert goals[servo_id] == stream.goal[report.sent - 1, j]
    assert all(torque[i] == 0 for i in stream.ids if i != servo or fault != "silent")


def test_setup_checks_the_bus(paper_robot, stream, layout):
    wrong = dict(layout)
    wrong[5] = "XC330-T181"
    with XC330Emulator(wrong) as emulator, pytest.raises(BusError, match="servo 5 is model 1210"):
        execute_stream(paper_robot, stream, emulator.port, FAST)
    missing = {k: v for k, v in layout.items() if k != 6}
    with XC330Emulator(missing) as emulator, pytest.raises(BusError, match="servo 6"):
        execute_stream(paper_robot, stream, emulator.port, FAST)


def test_a_stream_faster_than_the_bus_is_refused(paper_robot, stream):
    assert bus_rate_limit(57_600) < 100.0 < bus_rate_limit(1_000_000)
    with pytest.raises(InputError, match="does not fit a 57600 baud bus"):
        execute_stream(paper_robot, stream, "/dev/null", DynamixelOptions(baud=57_600))
