"""A trial with the squeeze controller in the loop: the stepped simulation, the sensors'
chain, the estimator and the controller, one bus period at a time.

Until the lift the servos follow the plan's stream, as open-loop. From the lift on, each
period the controller reads the last period's samples (the sensors' 1 kHz chain,
:class:`~hashi_plan.control.sensor.SensorModel`, averaged over the period), estimates the
contacts, and sets the press depth (:class:`~hashi_plan.control.squeeze.SqueezeController`);
each tip is then the plan's (the stream's goal, through the FK) pressed that far along its
contact normal, and the servos get its joints from the closed-form IK, rounded to their
ticks. The servos may move as fast as the stream's profile allows, or as the press needs to
be reached in the period.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.squeeze import SqueezeController
from hashi_plan.errors import LimitError
from hashi_plan.execute.stream import ServoStream
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.robot.model import Robot
from hashi_plan.sim.run import schedule
from hashi_plan.sim.scene import ServoModel
from hashi_plan.sim.stepper import SteppedSim
from hashi_plan.trials.draws import TrialDraw, true_plan

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ClosedRun:
    """What a closed-loop trial recorded, one row per step (as
    :class:`~hashi_plan.sim.run.SimRun`), and the controller's time per period [ms]."""

    times: FloatArray
    item_positions: FloatArray
    wrenches: FloatArray
    squeeze: FloatArray
    press: FloatArray
    loop_ms: tuple[float, ...]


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
    controller = _controller(robot, plan, ceiling)
    lift = plan.t[plan.phases.index("lift")]
    period = 1.0 / stream.rate
    parts, presses, loop_ms = [], [], []
    starts = np.r_[0, np.flatnonzero(np.diff(steps.sample)) + 1, len(steps.sample)]
    previous = 0
    for first, end in itertools.pairwise(starts):
        k, now = steps.sample[first], steps.times[first]
        goal = steps.goals[k]
        if parts and now >= lift:
            began = time.perf_counter()
            seen = (parts[-1], steps.times[previous:first])
            goal = _pressed(robot, plan, controller, goal, seen, steps, first, now, sensor, draw)
            loop_ms.append(1e3 * (time.perf_counter() - began))
        limit = np.maximum(steps.speed[k], np.abs(goal - sim.goal) / period) * sim.timestep
        parts.append(
            sim.advance(goal, limit, steps.arm_position[first:end], steps.arm_quaternion[first:end])
        )
        presses.append(np.full(end - first, controller.press))
        previous = first
    return ClosedRun(
        times=steps.times,
        item_positions=np.concatenate([p.item_positions for p in parts]),
        wrenches=np.concatenate([p.wrenches for p in parts]),
        squeeze=np.concatenate([p.squeeze for p in parts]),
        press=np.concatenate(presses),
        loop_ms=tuple(loop_ms),
    )


def _controller(robot: Robot, plan: Plan, ceiling: float) -> SqueezeController:
    """The controller of ``plan``'s grasp: its squeeze at the lift, the belief's item."""
    knot = plan.phases.index("lift")
    squeeze = float(np.mean([s.contact_force[knot] @ s.contact_normal[knot] for s in plan.sticks]))
    item = plan.item
    stiffness = 1.0 / (1.0 / item["contact_stiffness"] + 1.0 / plan.geometry["tip_stiffness"])
    return SqueezeController(robot, squeeze, ceiling, stiffness, item["friction"], item["mass"])


def _pressed(robot, plan, controller, goal, seen, steps, first, now, sensor, draw):
    """This period's goal joints ``(2, 3)``: the stream's, each tip pressed by the
    controller's depth along its contact normal; ``seen`` the last period's records and
    their times."""
    records, times = seen
    knot = min(int(np.searchsorted(plan.t, now, side="right")) - 1, len(plan.t) - 1)
    base = Rotation.from_quat(steps.arm_quaternion[first], scalar_first=True).as_matrix()
    normals = np.array([base.T @ s.contact_normal[knot] for s in plan.sticks])
    gravity = base.T @ (GRAVITY - plan.base_accelerations[knot])
    readings = np.array(
        [
            # each period and sensor its own noise, reproducible from the draw's seed
            np.mean(
                sensor.read(times, records.wrenches[:, k], draw.seed + 2 * first + k)[1], axis=0
            )
            for k in (0, 1)
        ]
    )
    press = controller.update(records.joints[-1], readings, normals, gravity)
    pressed = goal.copy()
    for stick in (0, 1):
        kinematics = robot.sticks[stick]
        tip = robot.tip_in_gripper(stick, kinematics.fk(goal[stick])) + press * normals[stick]
        try:
            joints = kinematics.ik(robot.tip_in_mount(stick, tip))
        except LimitError:
            continue  # beyond a limit: this tip keeps the plan's
        pressed[stick] = robot.ticks_to_joints(stick, robot.joints_to_ticks(stick, joints))
    return pressed
