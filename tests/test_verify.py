"""Plans executed open-loop in MuJoCo: the item is held, and the simulation can say no."""

from __future__ import annotations

import dataclasses
import subprocess

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.items import load_item
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.verify import ServoModel, verify_plan


@pytest.fixture(scope="module")
def grape(paper_robot):
    plan = plan_grasp(paper_robot, load_item("grape"))
    return plan, verify_plan(paper_robot, plan)


@pytest.mark.parametrize("name", ["edamame", "potsticker", "shrimp_small"])
def test_light_heavy_and_slippery_grasps_hold_in_mujoco(paper_robot, name):
    """Edamame (under 1 g), potsticker (29 g), small shrimp (friction 0.25)."""
    plan = plan_grasp(paper_robot, load_item(name))
    result = verify_plan(paper_robot, plan)
    assert result.passed, result.reasons
    assert not result.dropped and result.position_error < 1e-3
    assert np.all(result.peak_wrench[:, 3:] <= plan.limits["sensor_torque"])


def test_transport_protocol_holds_in_mujoco(paper_robot):
    plan = plan_grasp(paper_robot, load_item("sushi_roll"), GraspOptions(transport=True))
    assert plan.t[-1] > 14.0  # lift 25 cm and three 20 cm cycles at 0.2 m/s
    result = verify_plan(paper_robot, plan)
    assert result.passed, result.reasons
    lifted = result.item_positions[-1, 2] - result.item_positions[0, 2]
    assert lifted == pytest.approx(0.25, abs=1e-3)


@pytest.mark.slow
def test_the_rotation_trial_holds_a_round_item_only_if_the_upper_sock_keeps_squeezing(
    paper_robot,
):
    """At the 90 degree turn about Y the grasp line is vertical. With no least squeeze the
    optimum unloads the upper sock and the grape, balanced on the lower one, rolls off."""
    grape = load_item("grape")
    options = GraspOptions(transport=True, rotate=True)
    plan = plan_grasp(paper_robot, grape, options)
    axis = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()[:, :, 0]
    vertical = np.abs(axis[:, 2]) > 0.999
    assert np.any(vertical)
    for stick in plan.sticks:
        fn = np.einsum("ki,ki->k", stick.contact_force, stick.contact_normal)
        assert np.all(fn[vertical] >= options.min_squeeze - 1e-9)
    result = verify_plan(paper_robot, plan)
    assert result.passed, result.reasons
    loose = plan_grasp(paper_robot, grape, dataclasses.replace(options, min_squeeze=0.0))
    upper = min(
        np.min(np.einsum("ki,ki->k", s.contact_force, s.contact_normal)[vertical])
        for s in loose.sticks
    )
    assert upper < 1e-3
    assert verify_plan(paper_robot, loose).dropped


def test_simulated_sensor_matches_the_plan(grape):
    plan, result = grape
    # At rest the sensor carries the rod's weight (the plan's model) and, in the simulation,
    # the compliant sock's too.
    k0 = np.searchsorted(result.times, 0.05)
    sock = ServoModel().sock_mass * np.array([0.0, 0.0, -9.81])
    for index, stick in enumerate(plan.sticks):
        r_ws = Rotation.from_quat(stick.sensor_quaternion[1], scalar_first=True).as_matrix()
        expected = stick.sensor_wrench[1, :3] + r_ws.T @ sock
        np.testing.assert_allclose(result.wrenches[index, k0, :3], expected, atol=2e-4)
    # Once lifted, the squeeze the position servos produce is near what was planned.
    lift = plan.phases.index("lift") + 10
    k = np.searchsorted(result.times, plan.t[lift])
    planned = plan.sticks[0].sensor_wrench[lift]
    assert result.wrenches[0, k, 0] == pytest.approx(planned[0], rel=0.2)
    assert result.wrenches[0, k, 2] == pytest.approx(planned[2], rel=0.2)


def test_a_plan_without_squeeze_drops_the_item(paper_robot, grape):
    """The verifier can fail: command the touching pose without pressing in."""
    plan, _ = grape
    touch = plan.phases.index("squeeze")
    sticks = []
    for index, stick in enumerate(plan.sticks):
        joints = stick.joints.copy()
        joints[touch:, 1:] = joints[touch, 1:]  # horns held at the touch, no squeeze
        joints[touch:, 0] = joints[touch, 0]
        ticks = paper_robot.joints_to_ticks(index, joints)  # the servos' commands of them
        sticks.append(dataclasses.replace(stick, joints=joints, ticks=ticks))
    weak = dataclasses.replace(plan, sticks=(sticks[0], sticks[1]))
    result = verify_plan(paper_robot, weak)
    assert not result.passed and result.dropped
    assert any("dropped" in reason for reason in result.reasons)


@pytest.mark.parametrize(("counts_over", "passes"), [(0.25, True), (0.75, False)])
def test_the_sensor_check_allows_half_a_count_beyond_a_limit(
    paper_robot, grape, counts_over, passes
):
    """Move the plan's torque limit to just under the grape's simulated peak: a peak a quarter
    of a 10-bit count over the limit passes, three quarters fails, naming the sensor. A count
    is the measuring range's (2 x 125 mN m over 1024), whatever limit the plan keeps."""
    plan, result = grape
    peak = float(np.max(result.peak_wrench[:, 3:]))
    count = 2.0 * 0.125 / 2**10  # [N m]: the full range, -125 to +125 mN m, in 10 bits
    assert plan.limits["sensor_torque_range"] == 0.125
    limits = dict(plan.limits, sensor_torque=peak - counts_over * count)
    tight = verify_plan(paper_robot, dataclasses.replace(plan, limits=limits))
    assert tight.passed is passes, tight.reasons
    assert tight.wrench_allowed[1] == pytest.approx(limits["sensor_torque"] + count / 2)
    if not passes:
        assert any("sensor wrench" in reason for reason in tight.reasons)


def test_verify_command_line(grape, tmp_path):
    plan, _ = grape
    path = plan.save(tmp_path / "grape.json")
    result = subprocess.run(["hashi-plan", "verify", str(path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "PASS" in result.stdout and "peak sensor force" in result.stdout
