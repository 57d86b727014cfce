"""The authors' own geometry (profile ``as_built``) end to end: planned, re-checked from the
file, verified in MuJoCo, turned into servo commands and streamed to the emulated bus."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EMULATOR_LATENCY, EMULATOR_START_TIMEOUT

from hashi_plan.execute import XC330Emulator, build_stream
from hashi_plan.execute.dynamixel import DynamixelOptions, execute_stream
from hashi_plan.execute.homing import HomingOptions
from hashi_plan.plan import load_plan
from hashi_plan.plan.check import check_plan
from hashi_plan.planner import Planner
from hashi_plan.robot.model import load_robot
from hashi_plan.verify import verify_plan


@pytest.fixture(scope="module")
def as_built():
    return load_robot("as_built")


def test_the_as_built_robot_plans_verifies_and_streams(as_built, tmp_path):
    planner = Planner(as_built)
    plan = planner.grasp("grape")
    assert plan.geometry["l_c"] == pytest.approx(as_built.geometry.stick_length)
    # the file carries its geometry: re-read, it re-checks on its own
    loaded = load_plan(plan.save(tmp_path / "grape.json"))
    assert check_plan(loaded) == []
    result = verify_plan(as_built, loaded)
    assert result.passed, result.reasons
    stream = build_stream(as_built, loaded)
    # the stream's ticks are the robot's own conversion of the plan's joints
    for index in (0, 1):
        ticks = as_built.joints_to_ticks(index, loaded.sticks[index].joints[-1])
        np.testing.assert_array_equal(stream.goal[-1, 3 * index : 3 * index + 3], ticks)
    layout = {s.id: s.model for s in as_built.servos.servos}
    homing = HomingOptions(method="none")
    options = DynamixelOptions(
        baud=1_000_000,
        homing=homing,
        latency=EMULATOR_LATENCY,
        start_timeout=EMULATOR_START_TIMEOUT,
    )
    with XC330Emulator(layout, homed=True) as emulator:
        report = execute_stream(as_built, stream, emulator.port, options)
    assert report.completed and report.fault is None and report.sent == len(stream.t)
