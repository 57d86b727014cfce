"""The simulation driven one bus sample at a time, for a controller in the loop.

:func:`~hashi_plan.sim.run.execute_stream_sim` knows every command before the first step and
rolls the whole run out at once. A closed loop decides each sample's goals from what the
sensors read during the last, so :class:`SteppedSim` keeps the scene's state between
samples: each :meth:`SteppedSim.advance` rolls out one sample's steps (MuJoCo's ``rollout``,
the solver's warm start carried over, so that a run stepped sample by sample is the one
rolled out at once, to the bit) and returns what the simulation recorded over them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot
from hashi_plan.sim.scene import ServoModel, VerificationScene, build_scene, initial_qpos

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Addresses:
    """Where a compiled scene keeps what a run records."""

    actuators: NDArray[np.int_]  # (2, 3) actuator ids
    joints: NDArray[np.int_]  # (2, 3) qpos addresses of the actuated joints
    wrench: NDArray[np.int_]  # (2, 6) sensordata rows: force then torque, per stick
    touch: NDArray[np.int_]  # (2,) sensordata rows of the socks' touch sensors
    item: int  # qpos address of the item's free joint


def addresses(scene: VerificationScene) -> Addresses:
    """The addresses of ``scene``'s actuators, joints, sensors and item."""
    model = scene.model
    actuators = [[model.actuator(n).id for n in names] for names in scene.actuators]
    joints = [
        [model.joint(a.replace("_servo", "", 1)).qposadr[0] for a in names]
        for names in scene.actuators
    ]
    sensors = [[model.sensor_adr[model.sensor(n).id] for n in names] for names in scene.sensors]
    wrench = [[*range(f, f + 3), *range(t, t + 3)] for f, t in sensors]
    touch = [model.sensor_adr[model.sensor(name).id] for name in scene.touch]
    body = model.body(scene.item_body).id
    item = int(model.jnt_qposadr[model.body_jntadr[body]])
    return Addresses(*(np.asarray(a) for a in (actuators, joints, wrench, touch)), item)


@dataclass(frozen=True)
class Records:
    """What the simulation recorded, one row per step (see
    :class:`~hashi_plan.sim.run.SimRun` for the meaning and units of each)."""

    item_positions: FloatArray
    item_quaternions: FloatArray
    wrenches: FloatArray
    squeeze: FloatArray
    joints: FloatArray


def records(model, where: Addresses, state: FloatArray, sensordata: FloatArray) -> Records:
    """The records of one rollout's ``state`` and ``sensordata`` (``(T, ...)``)."""
    qpos = state[:, 1 : 1 + model.nq]  # FULLPHYSICS: time, qpos, qvel, act, ...
    # MuJoCo reports what the parent exerts on the sensor body; the plan's convention is the
    # load the stick below exerts: the opposite sign.
    return Records(
        item_positions=qpos[:, where.item : where.item + 3],
        item_quaternions=qpos[:, where.item + 3 : where.item + 7],
        wrenches=-sensordata[:, where.wrench],
        squeeze=sensordata[:, where.touch],
        joints=qpos[:, where.joints],
    )


def start_state(robot: Robot, scene: VerificationScene, plan: Plan):
    """The scene's data and full physics state at the plan's first knot, at rest."""
    import mujoco

    model = scene.model
    data = mujoco.MjData(model)
    data.qpos[:] = initial_qpos(robot, scene, plan)
    mujoco.mj_forward(model, data)
    physics = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, physics))
    mujoco.mj_getState(model, data, state, physics)
    return data, state


def control_spec() -> int:
    """The ``control_spec`` of a step's control row (servo controls, arm position and
    quaternion)."""
    import mujoco

    return int(
        mujoco.mjtState.mjSTATE_CTRL
        | mujoco.mjtState.mjSTATE_MOCAP_POS
        | mujoco.mjtState.mjSTATE_MOCAP_QUAT
    )


class SteppedSim:
    """The verification scene of ``plan`` (the true world's), stepped a sample at a time.

    Args:
        robot: the robot.
        plan: the plan whose scene and start this is.
        servo: the simulated servos and mechanism.
        goal: what the servos hold at the start, joints ``(2, 3)`` (``None``: the plan's
            first joints; a stream's first goal is those rounded to ticks).

    Attributes:
        timestep: the simulation step [s].
        goal: the servos' tracked goal at the last step, joints ``(2, 3)``.
        tracked: the tracked goal at each step of the last :meth:`advance`, ``(n, 2, 3)``.
    """

    def __init__(
        self,
        robot: Robot,
        plan: Plan,
        servo: ServoModel | None = None,
        goal: FloatArray | None = None,
    ) -> None:
        self.scene = build_scene(robot, plan, servo or ServoModel())
        self.model = self.scene.model
        self.where = addresses(self.scene)
        self.data, self.state = start_state(robot, self.scene, plan)
        self.warmstart: FloatArray | None = None  # the first rollout starts as a whole one does
        self.timestep = float(self.model.opt.timestep)
        start = [plan.sticks[k].joints[0] for k in (0, 1)] if goal is None else goal
        self.goal = np.array(start, dtype=float)
        self.tracked = self.goal[None].copy()

    def advance(
        self,
        target: FloatArray,
        step_limit: FloatArray,
        arm_position: FloatArray,
        arm_quaternion: FloatArray,
    ) -> Records:
        """Step once per row of ``arm_position`` ``(n, 3)`` and ``arm_quaternion`` ``(n, 4)``
        (the arm's pose at each step), the servos' goal moving toward ``target`` ``(2, 3)``
        by at most ``step_limit`` ``(2, 3)`` a step, as in
        :func:`~hashi_plan.sim.run.rate_limited`."""
        from mujoco import rollout

        n = len(arm_position)
        reach = np.arange(1, n + 1)[:, None, None] * step_limit
        tracked = self.goal + np.clip(target - self.goal, -reach, reach)
        ctrl = np.zeros((n, self.model.nu))
        for stick in (0, 1):
            ctrl[:, self.where.actuators[stick]] = tracked[:, stick]
        control = np.concatenate([ctrl, arm_position, arm_quaternion], axis=1)
        state, sensordata = rollout.rollout(
            self.model,
            self.data,
            self.state,
            control[None],
            control_spec=control_spec(),
            nstep=n,
            initial_warmstart=self.warmstart,
        )
        self.state = state[0, -1].copy()
        self.warmstart = self.data.qacc_warmstart.copy()
        self.goal, self.tracked = tracked[-1], tracked
        return records(self.model, self.where, state[0], sensordata[0])
