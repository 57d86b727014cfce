"""The simulation backend: a servo stream executed in MuJoCo, headless.

The same scene as :mod:`hashi_plan.verify` (the loop-closed gripper welded to the arm, the item,
the support, position servos, F/T sensors), stepped at 2 kHz: the near-rigid contacts and
loops a squeeze needs have a 2 ms time constant, which MuJoCo needs at least two steps to
resolve (at 1 kHz the grip is lost). Each bus sample's goal ticks are decoded to joint
values and held for one bus period; every servo moves toward its goal no faster than the
sample's profile velocity, as a Dynamixel in velocity-based profile mode does. Nothing reads the
simulated state back into the commands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from hashi_plan.execute.stream import VELOCITY_UNIT, ServoStream
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot
from hashi_plan.robot.servos import ROLES
from hashi_plan.verify.scene import ServoModel, build_scene


@dataclass(frozen=True)
class SimRun:
    """What the simulation recorded, one row per step.

    Attributes:
        times: [s] (negative while settling before the plan starts).
        item_positions: item centre [m], ``(T, 3)``.
        item_quaternion: the item's final orientation (w, x, y, z).
        wrenches: F/T readings, plan convention (load below the sensor, sensor frame),
            ``(T, 2, 6)`` [N, N m].
        joints: actuated joint positions (travel, pitch, yaw) per stick, ``(T, 2, 3)``.
        goals: the joint goals the servos were tracking, ``(T, 2, 3)``.
        timestep: simulation step [s].
    """

    times: NDArray[np.float64]
    item_positions: NDArray[np.float64]
    item_quaternion: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    joints: NDArray[np.float64]
    goals: NDArray[np.float64]
    timestep: float


def execute_stream_sim(
    robot: Robot,
    plan: Plan,
    stream: ServoStream,
    *,
    servo: ServoModel | None = None,
    settle_before: float = 0.2,
    settle_after: float = 0.3,
) -> SimRun:
    """Run ``stream`` (built from ``plan``) in MuJoCo along the plan's arm motion."""
    import mujoco

    from hashi_plan.verify.simulate import initial_qpos

    servo = servo or ServoModel()
    scene = build_scene(robot, plan, servo)
    model = scene.model
    data = mujoco.MjData(model)
    data.qpos[:] = initial_qpos(robot, scene, plan)
    mujoco.mj_forward(model, data)

    goals_joint = np.stack(
        [robot.ticks_to_joints(k, stream.goal[:, 3 * k : 3 * k + 3]) for k in (0, 1)], axis=1
    )
    # profile velocity -> joint speed: ticks/s over ticks per joint unit
    per_unit = np.array([[robot.servos.servo(k, r).ticks_per_unit for r in ROLES] for k in (0, 1)])
    ticks_per_s = stream.profile_velocity * VELOCITY_UNIT / 60.0 * robot.servos.ticks_per_revolution
    speed = ticks_per_s.reshape(-1, 2, 3) / per_unit
    slerp = Slerp(plan.t, Rotation.from_quat(plan.base_quaternion, scalar_first=True))
    actuators = [[model.actuator(n).id for n in names] for names in scene.actuators]
    sensors = [[model.sensor_adr[model.sensor(n).id] for n in names] for names in scene.sensors]
    joint_adr = [
        [model.joint(a.replace("_servo", "", 1)).qposadr[0] for a in names]
        for names in scene.actuators
    ]
    item = model.body(scene.item_body).id
    dt = model.opt.timestep
    steps = round((plan.t[-1] + settle_after + settle_before) / dt)
    # Everything that does not depend on the simulated state, for all steps at once.
    times = np.arange(steps) * dt - settle_before
    t_plan = np.clip(times, plan.t[0], plan.t[-1])
    arm_position = np.column_stack(
        [np.interp(t_plan, plan.t, plan.base_position[:, i]) for i in range(3)]
    )
    arm_quaternion = slerp(t_plan).as_quat(scalar_first=True)
    sample = np.minimum(
        np.floor(np.maximum(times, 0.0) * stream.rate + 1e-9).astype(int), len(stream.t) - 1
    )
    positions = np.empty((steps, 3))
    readings = np.empty((steps, 2, 6))
    joints = np.empty((steps, 2, 3))
    tracked = np.empty((steps, 2, 3))
    ctrl = [np.asarray(a) for a in actuators]
    # per stick: force then torque rows of sensordata
    sensor_index = np.array([[*range(a, a + 3), *range(b, b + 3)] for a, b in sensors])
    adr = np.asarray(joint_adr)
    goal = goals_joint[0].copy()
    for step in range(steps):
        data.mocap_pos[0] = arm_position[step]
        data.mocap_quat[0] = arm_quaternion[step]
        k = sample[step]
        limit = speed[k] * dt
        goal += np.clip(goals_joint[k] - goal, -limit, limit)
        data.ctrl[ctrl[0]] = goal[0]
        data.ctrl[ctrl[1]] = goal[1]
        mujoco.mj_step(model, data)
        positions[step] = data.xpos[item]
        readings[step] = data.sensordata[sensor_index]
        joints[step] = data.qpos[adr]
        tracked[step] = goal
    # MuJoCo reports what the parent exerts on the sensor body; the plan's convention is the
    # load the stick below exerts: the opposite sign.
    readings *= -1.0
    return SimRun(
        times=times,
        item_positions=positions,
        item_quaternion=data.xquat[item].copy(),
        wrenches=readings,
        joints=joints,
        goals=tracked,
        timestep=dt,
    )
