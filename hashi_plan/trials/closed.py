"""A trial with the squeeze controller in the loop: the stepped simulation, the sensors'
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

from hashi_plan.control.loop import ControlTrace, SqueezeLoop
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.sources import SimulatedSource
from hashi_plan.execute.stream import ServoStream
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot
from hashi_plan.sim.run import schedule
from hashi_plan.sim.scene import ServoModel
from hashi_plan.sim.stepper import SteppedSim
from hashi_plan.trials.draws import TrialDraw, true_plan

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ClosedRun:
    """What a closed-loop trial recorded, one row per step (as
    :class:`~hashi_plan.sim.run.SimRun`), and the loop's trace per period."""

    times: FloatArray
    item_positions: FloatArray
    wrenches: FloatArray
    squeeze: FloatArray
    press: FloatArray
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
) -> ClosedRun:
    """Run ``plan``'s stream on the world of ``draw`` with the squeeze controller."""
    world = true_plan(plan, draw)
    steps = schedule(robot, plan, stream, ServoModel().timestep)
    sim = SteppedSim(robot, world, goal=steps.goals[0])  # the scene's default servos
    source = SimulatedSource(sensor, draw.seed)
    loop = SqueezeLoop(robot, plan, source, ceiling=ceiling, sensor=sensor)
    period = 1.0 / stream.rate
    parts, presses = [], []
    starts = np.r_[0, np.flatnonzero(np.diff(steps.sample)) + 1, len(steps.sample)]
    for first, end in itertools.pairwise(starts):
        k = steps.sample[first]
        goal = steps.goals[k]
        if parts:
            goal = loop.command(steps.times[first], goal, parts[-1].joints[-1])
        limit = np.maximum(steps.speed[k], np.abs(goal - sim.goal) / period) * sim.timestep
        parts.append(
            sim.advance(goal, limit, steps.arm_position[first:end], steps.arm_quaternion[first:end])
        )
        source.feed(steps.times[first:end], parts[-1].wrenches)
        presses.append(np.full(end - first, loop.controller.press))
    return ClosedRun(
        times=steps.times,
        item_positions=np.concatenate([p.item_positions for p in parts]),
        wrenches=np.concatenate([p.wrenches for p in parts]),
        squeeze=np.concatenate([p.squeeze for p in parts]),
        press=np.concatenate(presses),
        trace=loop.trace(),
    )
