"""Trials under uncertainty: the draws, the sensor chain, the true world, one trial against
the plan's own forces and MuJoCo's verification, and the trials' counts."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.control.loop import squeeze_ceiling
from hashi_plan.control.sensor import COUNTS, SensorModel
from hashi_plan.errors import InputError
from hashi_plan.execute.stream import build_stream
from hashi_plan.items import load_item
from hashi_plan.planner import Planner
from hashi_plan.rack import Rack
from hashi_plan.trials import PROTOCOLS, RANGES, TrialDraw, draw_trials, run_trial, run_trials
from hashi_plan.trials.draws import true_plan
from hashi_plan.trials.run import holdable
from hashi_plan.verify.simulate import verify_plan


@pytest.fixture(scope="module")
def planner(paper_robot) -> Planner:
    return Planner(paper_robot)


@pytest.fixture(scope="module")
def lift(planner):
    plan = planner.grasp("grape", PROTOCOLS["lift"])
    return plan, build_stream(planner.robot, plan, 100.0)


def test_the_draws_are_seeded_and_within_their_ranges():
    draws = draw_trials(200, seed=4)
    assert draws == draw_trials(200, seed=4) and draws != draw_trials(200, seed=5)
    for name in ("friction", "mass", "stiffness", "yaw"):
        values = np.array([getattr(d, name) for d in draws])
        low, high = RANGES[name]
        assert low <= values.min() and values.max() <= high
        assert values.max() - values.min() > 0.8 * (high - low)  # the range is used
    offsets = np.array([d.offset for d in draws])
    assert np.all(np.abs(offsets) <= RANGES["offset"][1])
    for bad in ({"n": 0, "seed": 0}, {"n": 2.5, "seed": 0}, {"n": 3, "seed": -1}):
        with pytest.raises(InputError):
            draw_trials(**bad)


def test_the_sensor_reads_whole_counts_at_1_khz_and_saturates_at_its_range():
    sensor = SensorModel(noise=0.0)
    times = np.arange(2000) * 5e-4  # 1 s of 0.5 ms steps
    true = np.tile([1.2345, -3.3, 24.9, 0.01, -0.1249, 0.0], (len(times), 1))
    true[1000:, 2] = 30.0  # beyond the range from 0.5 s on
    sampled, readings = sensor.read(times, true, seed=0)
    assert len(sampled) == 1000 and np.allclose(np.diff(sampled), 1e-3)
    counts = readings / sensor.resolution
    assert np.array_equal(counts, np.round(counts))
    assert np.all(np.abs(readings[:500] - true[0]) <= 0.5 * sensor.resolution + 1e-15)
    assert readings[-1, 2] == pytest.approx((COUNTS // 2 - 1) * sensor.resolution[2])
    assert sensor.over_range(true) and not sensor.over_range(true[:1000])
    noisy = SensorModel(noise=2.0).read(times, true, seed=1)[1][:500, 0]
    assert 1.5 < np.std(noisy / sensor.resolution[0]) < 2.5  # the noise it was given


def test_the_true_world_is_the_plan_with_the_draw_applied(lift):
    plan, _ = lift
    draw = TrialDraw(friction=0.5, mass=1.2, stiffness=0.7, offset=(0.002, -0.001), yaw=0.1)
    world = true_plan(plan, draw)
    assert world.item["friction"] == pytest.approx(0.5 * plan.item["friction"])
    assert world.item["mass"] == pytest.approx(1.2 * plan.item["mass"])
    assert world.item["contact_stiffness"] == pytest.approx(0.7 * plan.item["contact_stiffness"])
    np.testing.assert_allclose(
        world.object_position[0] - plan.object_position[0], [0.002, -0.001, 0.0], atol=1e-15
    )
    turn = (
        Rotation.from_quat(world.object_quaternion[0], scalar_first=True)
        * Rotation.from_quat(plan.object_quaternion[0], scalar_first=True).inv()
    )
    np.testing.assert_allclose(turn.as_rotvec(), [0.0, 0.0, 0.1], atol=1e-12)


def test_a_draw_is_holdable_while_friction_carries_the_weight_within_the_ceiling(planner):
    """Two contacts carry the weight by friction alone: holdable while
    m g (1 + a/g) <= 2 mu f_n with f_n at most the ceiling, so the friction at which it
    stops being holdable is m g / (2 mu ceiling), a little more for the lift's accelerations
    (the grape: 0.18 of the belief's)."""
    grape, options = load_item("grape"), PROTOCOLS["lift"]
    ceiling = squeeze_ceiling(planner.robot, grape, options)
    edge = grape.mass * 9.81 / (2.0 * grape.friction * ceiling)
    verdicts = [
        holdable(planner, grape, options, TrialDraw(friction=f), ceiling)
        for f in (0.8 * edge, 0.95 * edge, 1.15 * edge, 1.5 * edge, 1.0)
    ]
    assert verdicts == [False, False, True, True, True]
    assert not holdable(planner, grape, options, TrialDraw(friction=1.5 * edge, mass=1.5), ceiling)


@pytest.mark.slow
def test_the_believed_world_holds_as_verify_says_and_squeezes_as_planned(planner, lift):
    plan, stream = lift
    trial = run_trial(planner.robot, plan, stream, TrialDraw())
    assert trial.held == verify_plan(planner.robot, plan).passed is True
    planned = max(np.max(np.sum(s.contact_force * s.contact_normal, axis=1)) for s in plan.sticks)
    # MuJoCo's contact force (the touch sensors) against the planner's normal force
    assert trial.peak_squeeze == pytest.approx(planned, rel=0.15)
    assert not trial.damaged and not trial.sensor_over


@pytest.mark.slow
def test_friction_far_below_the_belief_drops_the_item_at_the_lift(planner, lift):
    """With a fifth of the friction, mu = 0.08 against the 0.2 the plan's margin of two
    keeps: the squeeze planned for twice the friction needed cannot carry the weight."""
    plan, stream = lift
    trial = run_trial(planner.robot, plan, stream, TrialDraw(friction=0.2))
    assert not trial.held and trial.dropped_phase == "lift"
    assert trial.dropped_at > plan.t[plan.phases.index("lift")]


@pytest.mark.slow
def test_the_trials_do_not_depend_on_the_worker_count(planner):
    grape = load_item("grape")
    one = run_trials(planner, grape, "lift", n=4, seed=3, workers=1).to_record()
    two = run_trials(planner, grape, "lift", n=4, seed=3, workers=2).to_record()
    assert one == two
    assert one["held"] + one["dropped"] == 4
    for key in ("item", "protocol", "controller", "n", "held", "dropped", "damaged"):
        assert key in one
    assert {"sensor_over", "loop_ms_p50", "loop_ms_p99", "holdable"} <= one.keys()


def test_bad_trial_requests_are_one_line_before_anything_is_planned(tmp_path):
    for arguments, message in (
        (["--n", "0"], "the number of trials must be a whole number >= 1"),
        (["--seed", "-2"], "the seed must be a whole number >= 0"),
        (["--protocol", "juggle"], "invalid choice: 'juggle'"),
    ):
        result = subprocess.run(
            [sys.executable, "-m", "hashi_plan", "trials", "--item", "grape", *arguments],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode == 2 and message in result.stderr


@pytest.mark.slow
def test_the_cli_prints_one_json_object():
    result = subprocess.run(
        [sys.executable, "-m", "hashi_plan", "trials", "--item", "grape", "--n", "2", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    record = json.loads(result.stdout)
    assert record["n"] == 2 and len(record["trials"]) == 2


@pytest.mark.slow
def test_a_lift_off_a_rack_runs_open_loop_and_reads_its_shelf(planner):
    """The tuna nigiri on the lower stick's shaft: its trials run open-loop, and in the
    believed world the shaft's touch sensor reads the lower contact's squeeze (the plan's,
    within 5 %); the closed loop, whose estimator models sock contacts, is refused before
    anything is planned."""
    rack = Rack(slot=0.020, height=0.025)
    tuna = load_item("tuna_nigiri")
    with pytest.raises(InputError, match="a lift's shaft contact is not modelled"):
        run_trials(planner, tuna, "lift", n=1, seed=0, controller="closed", strategy="lift",
                   rack=rack)  # fmt: skip
    summary = run_trials(planner, tuna, "lift", n=2, seed=0, strategy="lift", rack=rack)
    assert summary.to_record()["n"] == 2
    options = dataclasses.replace(PROTOCOLS["lift"], strategy="lift", rack=rack)
    plan = planner.grasp(tuna, options)
    believed = run_trial(planner.robot, plan, build_stream(planner.robot, plan, 100.0), TrialDraw())
    planned = max(float(np.max(np.sum(s.contact_force * s.contact_normal, axis=1)))
                  for s in plan.sticks)  # fmt: skip
    assert believed.held and believed.peak_squeeze == pytest.approx(planned, rel=0.05)
