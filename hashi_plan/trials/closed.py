"""A run with the squeeze controller in the loop: the stepped simulation, the sensors'
chain, and the loop every backend runs (:class:`~hashi_plan.control.loop.SqueezeLoop`), one
bus period at a time.

Each period the simulation's records of the last one are fed to the simulated sensors
(:class:`~hashi_plan.control.sources.SimulatedSource`: 1 kHz, noise, whole counts), and the
loop turns them, the joints measured at the period's end and the stream's goal into this
period's goal. Until the lift that is the stream's goal, as open-loop. The servos may move
as fast as the stream's profile allows, or as the press needs to be reached in the period.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hashi_plan.control.loop import SqueezeLoop
from hashi_plan.control.replan import Replanner
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.sources import SimulatedSource
from hashi_plan.control.trace import ControlTrace
from hashi_plan.execute.stream import ServoStream
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot
from hashi_plan.sim.run import SimRun, schedule
from hashi_plan.sim.scene import ServoModel
from hashi_plan.sim.stepper import SteppedSim
from hashi_plan.trials.draws import TrialDraw, true_plan

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ClosedRun:
    """A closed-loop run.

    Attributes:
        sim: what the simulation recorded, one row per step.
        press: the press depth in force at each step [m], ``(T,)``.
        commanded: the goals commanded per bus sample [tick], ``(N, 6)``.
        trace: the loop's record per controlled period (and its re-plans).
    """

    sim: SimRun
    press: FloatArray
    commanded: NDArray[np.int64]
    trace: ControlTrace

    @property
    def loop_ms(self) -> tuple[float, ...]:
        """The loop's compute time per period [ms]."""
        return tuple(self.trace.loop_ms.tolist())


def closed_loop_run(
    robot: Robot,
    plan: Plan,
    stream: ServoStream,
    draw: TrialDraw,
    *,
    ceiling: float,
    sensor: SensorModel,
    replanner: Replanner | None = None,
) -> ClosedRun:
    """Run ``plan``'s stream on the world of ``draw`` with the squeeze controller (and
    ``replanner`` re-planning the rest of the motion; its solves inline, so that the run
    stays reproducible: :mod:`~hashi_plan.control.replan`)."""
    world = true_plan(plan, draw)
    steps = schedule(robot, plan, stream, ServoModel().timestep)
    sim = SteppedSim(robot, world, goal=steps.goals[0])  # the scene's default servos
    source = SimulatedSource(sensor, draw.seed)
    loop = SqueezeLoop(robot, plan, source, ceiling=ceiling, sensor=sensor, replanner=replanner)
    period = 1.0 / stream.rate
    parts, tracked, presses, commanded = [], [], [], []
    starts = np.r_[0, np.flatnonzero(np.diff(steps.sample)) + 1, len(steps.sample)]
    for first, end in itertools.pairwise(starts):  # one bus sample's steps at a time
        k = steps.sample[first]
        goal = steps.goals[k]
        if parts:
            goal = loop.command(steps.times[first], goal, parts[-1].joints[-1])
        limit = np.maximum(steps.speed[k], np.abs(goal - sim.goal) / period) * sim.timestep
        parts.append(
            sim.advance(goal, limit, steps.arm_position[first:end], steps.arm_quaternion[first:end])
        )
        tracked.append(sim.tracked)
        source.feed(steps.times[first:end], parts[-1].wrenches)
        presses.append(np.full(end - first, loop.controller.press))
        commanded.append(np.concatenate([robot.joints_to_ticks(s, goal[s]) for s in (0, 1)]))
    quaternions = np.concatenate([p.item_quaternions for p in parts])
    run = SimRun(
        times=steps.times,
        item_positions=np.concatenate([p.item_positions for p in parts]),
        item_quaternion=quaternions[-1] / np.linalg.norm(quaternions[-1]),
        item_quaternions=quaternions,
        wrenches=np.concatenate([p.wrenches for p in parts]),
        joints=np.concatenate([p.joints for p in parts]),
        goals=np.concatenate(tracked),
        timestep=sim.timestep,
        squeeze=np.concatenate([p.squeeze for p in parts]),
    )
    return ClosedRun(run, np.concatenate(presses), np.array(commanded), loop.trace())
