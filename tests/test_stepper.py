"""The simulation stepped a bus sample at a time is the one rolled out at once."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hashi_plan.execute.stream import VELOCITY_UNIT, build_stream
from hashi_plan.planner import Planner
from hashi_plan.robot.servos import ROLES
from hashi_plan.sim.run import arm_path, execute_stream_sim
from hashi_plan.sim.stepper import SteppedSim


@pytest.mark.slow
def test_a_run_stepped_sample_by_sample_is_the_run_rolled_out_at_once(paper_robot):
    """The grape's grasp: its stream fed to the stepped simulation a bus sample at a time,
    with the solver's warm start carried from one to the next, gives every record of the
    open-loop run to the bit."""
    robot = paper_robot
    plan = Planner(robot).grasp("grape")
    stream = build_stream(robot, plan, 100.0)
    settle_before, settle_after = 0.2, 0.3
    whole = execute_stream_sim(
        robot, plan, stream, settle_before=settle_before, settle_after=settle_after
    )
    goals = np.stack(
        [robot.ticks_to_joints(k, stream.goal[:, 3 * k : 3 * k + 3]) for k in (0, 1)], axis=1
    )
    sim = SteppedSim(robot, plan, goal=goals[0])  # the servos hold the stream's first goal
    dt = sim.timestep
    times = np.arange(round((plan.t[-1] + settle_after + settle_before) / dt)) * dt - settle_before
    sample = np.minimum(
        np.floor(np.maximum(times, 0.0) * stream.rate + 1e-9).astype(int), len(stream.t) - 1
    )
    per_unit = np.array([[robot.servos.servo(k, r).ticks_per_unit for r in ROLES] for k in (0, 1)])
    ticks_per_s = stream.profile_velocity * VELOCITY_UNIT / 60.0 * robot.servos.ticks_per_revolution
    speed = ticks_per_s.reshape(-1, 2, 3) / per_unit
    position, quaternion = arm_path(plan, np.clip(times, plan.t[0], plan.t[-1]))
    parts = []
    starts = np.r_[0, np.flatnonzero(np.diff(sample)) + 1, len(sample)]
    for first, last in itertools.pairwise(starts):
        k = sample[first]
        parts.append(
            sim.advance(goals[k], speed[k] * dt, position[first:last], quaternion[first:last])
        )
    for name in ("item_positions", "item_quaternions", "wrenches", "squeeze", "joints"):
        stepped = np.concatenate([getattr(part, name) for part in parts])
        np.testing.assert_array_equal(stepped, getattr(whole, name), err_msg=name)
