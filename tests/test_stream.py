"""Servo command streams: resampling, units, limits checked before anything is written."""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess

import numpy as np
import pytest

from hashi_plan.errors import InputError, TickLimitError
from hashi_plan.execute import StreamLimitError, build_stream
from hashi_plan.execute.stream import VELOCITY_UNIT
from hashi_plan.items import load_item
from hashi_plan.primitives.grasp.solve import plan_grasp


@pytest.fixture(scope="module")
def plan(paper_robot):
    return plan_grasp(paper_robot, load_item("grape"))


def test_goals_are_the_plan_resampled_and_converted(paper_robot, plan):
    stream = build_stream(paper_robot, plan, rate=100.0)
    assert stream.ids == (1, 2, 3, 4, 5, 6)
    np.testing.assert_allclose(np.diff(stream.t), 0.01, atol=1e-12)
    assert stream.t[-1] == pytest.approx(plan.t[-1], abs=0.01)
    # Goals decode to the plan's commanded joints within half a tick.
    for stick in (0, 1):
        back = paper_robot.ticks_to_joints(stick, stream.goal[:, 3 * stick : 3 * stick + 3])
        expected = np.column_stack(
            [np.interp(stream.t, plan.t, plan.sticks[stick].joints[:, i]) for i in range(3)]
        )
        servos = [paper_robot.servos.servo(stick, r) for r in ("linear", "pitch", "yaw")]
        half_tick = np.array([0.5 / s.ticks_per_unit for s in servos])
        assert np.all(np.abs(back - expected) <= half_tick + 1e-15)
    # At the plan's own knots the goals are the plan's ticks.
    k = np.searchsorted(stream.t, plan.t[5])
    np.testing.assert_array_equal(stream.goal[k, :3], plan.sticks[0].ticks[5])


def test_profile_velocity_lets_each_step_finish_in_one_period(paper_robot, plan):
    stream = build_stream(paper_robot, plan, rate=50.0)
    step = np.abs(np.diff(stream.goal, axis=0))  # ticks per period
    reachable = stream.profile_velocity[:-1] * VELOCITY_UNIT / 60.0 * 4096 / stream.rate
    assert np.all(reachable >= step)
    assert np.all(stream.profile_velocity >= 1) and np.all(stream.profile_acceleration >= 1)


def test_too_fast_or_out_of_range_streams_are_refused(paper_robot, plan, tmp_path):
    fast = plan.sticks[0].joints.copy()
    fast[:20, 1] -= 0.1  # a 0.4 rad jump of the pitch horn between two knots 50 ms apart:
    fast[20:, 1] += 0.3  # 8 rad/s = 76 rev/min against the rated 65, all within range
    jumpy = dataclasses.replace(
        plan,
        sticks=(
            dataclasses.replace(
                plan.sticks[0], joints=fast, ticks=paper_robot.joints_to_ticks(0, fast)
            ),
            plan.sticks[1],
        ),
    )
    with pytest.raises(StreamLimitError) as info:
        build_stream(paper_robot, jumpy, rate=100.0)
    assert "servo 2 speed" in str(info.value) and info.value.value > info.value.upper
    beyond = plan.sticks[1].joints.copy()
    beyond[-1, 2] = np.radians(25.0)
    wide = dataclasses.replace(
        plan, sticks=(plan.sticks[0], dataclasses.replace(plan.sticks[1], joints=beyond))
    )
    with pytest.raises(TickLimitError, match="servo 6"):  # a joint past its servo's ticks
        build_stream(paper_robot, wide)
    # from the command line: nothing is written when a check fails
    path = tmp_path / "jumpy.json"
    jumpy.save(path)
    out = tmp_path / "out.csv"
    result = subprocess.run(
        ["hashi-plan", "export", str(path), "--csv", str(out)], capture_output=True, text=True
    )
    assert result.returncode == 2 and not out.exists()


def test_csv_and_json_exports_round_trip(paper_robot, plan, tmp_path):
    stream = build_stream(paper_robot, plan)
    with open(stream.save_csv(tmp_path / "s.csv"), newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0][:4] == ["t", "id1_goal", "id1_velocity", "id1_acceleration"]
    table = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(table[:, 1::3], stream.goal)
    doc = json.loads(stream.save_json(tmp_path / "s.json").read_text())
    assert doc["schema"] == "hashi-stream/1" and doc["ids"] == [1, 2, 3, 4, 5, 6]
    np.testing.assert_array_equal(np.array(doc["profile_velocity"]), stream.profile_velocity)


def test_a_stream_keeps_the_last_knot_and_refuses_a_rate_that_skips_knots(paper_robot, plan):
    """Samples every period up to the first at or after the plan's end, which holds the
    plan's last knot (at a rate that does not divide the plan's duration, the last knot was
    dropped); a period longer than the plan's longest knot interval is refused, naming the
    rate the plan needs."""
    duration = plan.t[-1]
    for rate in (100.0, 30.0, 20.0):
        stream = build_stream(paper_robot, plan, rate)
        assert stream.t[-1] >= duration - 1e-12 and stream.t[-1] - duration < 1.0 / rate
        assert np.all(np.diff(stream.t) == pytest.approx(1.0 / rate))
        last = np.concatenate([s.ticks[-1] for s in plan.sticks])
        np.testing.assert_array_equal(stream.goal[-1], last)
    slowest = 1.0 / np.max(np.diff(plan.t))
    with pytest.raises(InputError, match=f"use at least {slowest:.0f} Hz"):
        build_stream(paper_robot, plan, 0.9 * slowest)


def test_ticks_that_are_not_the_joints_are_refused(paper_robot, plan, tmp_path):
    """A tick edited in the file disagrees with the joint the stream is made from: export
    refuses the plan, naming the servo, the time and both values, instead of recomputing."""
    ticks = plan.sticks[1].ticks.copy()
    k = plan.knots // 2
    ticks[k, 1] += 3
    edited = dataclasses.replace(
        plan, sticks=(plan.sticks[0], dataclasses.replace(plan.sticks[1], ticks=ticks))
    )
    with pytest.raises(InputError, match=rf"servo 5 \(pitch\) has {ticks[k, 1]}, its joint"):
        build_stream(paper_robot, edited)
    path = edited.save(tmp_path / "edited.json")
    out = tmp_path / "out.csv"
    result = subprocess.run(
        ["hashi-plan", "export", str(path), "--csv", str(out)], capture_output=True, text=True
    )
    assert result.returncode == 2 and not out.exists()
    assert "ticks are not its joints" in result.stderr and len(result.stderr.splitlines()) == 1
