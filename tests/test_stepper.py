"""The simulation stepped a bus sample at a time is the one rolled out at once."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hashi_plan.execute.stream import build_stream
from hashi_plan.planner import Planner
from hashi_plan.sim.run import execute_stream_sim, schedule
from hashi_plan.sim.stepper import SteppedSim


@pytest.mark.slow
def test_a_run_stepped_sample_by_sample_is_the_run_rolled_out_at_once(paper_robot):
    """The grape's grasp: its stream fed to the stepped simulation a bus sample at a time,
    with the solver's warm start carried from one to the next, gives every record of the
    open-loop run to the bit."""
    robot = paper_robot
    plan = Planner(robot).grasp("grape")
    stream = build_stream(robot, plan, 100.0)
    whole = execute_stream_sim(robot, plan, stream)
    steps = schedule(robot, plan, stream, whole.timestep)
    sim = SteppedSim(robot, plan, goal=steps.goals[0])  # the servos hold the stream's first goal
    parts = []
    starts = np.r_[0, np.flatnonzero(np.diff(steps.sample)) + 1, len(steps.sample)]
    for first, last in itertools.pairwise(starts):
        k = steps.sample[first]
        parts.append(
            sim.advance(
                steps.goals[k],
                steps.speed[k] * sim.timestep,
                steps.arm_position[first:last],
                steps.arm_quaternion[first:last],
            )
        )
    for name in ("item_positions", "item_quaternions", "wrenches", "squeeze", "joints"):
        stepped = np.concatenate([getattr(part, name) for part in parts])
        np.testing.assert_array_equal(stepped, getattr(whole, name), err_msg=name)
