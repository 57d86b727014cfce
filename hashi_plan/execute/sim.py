"""The simulation backend: a servo stream executed in MuJoCo, headless.

The same scene as :mod:`hashi_plan.verify` (the loop-closed gripper welded to the arm, the item,
the support, position servos, F/T sensors). Each bus sample's goal ticks are decoded to joint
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
    goal = goals_joint[0].copy()
    steps = round((plan.t[-1] + settle_after + settle_before) / dt)
    times, positions, readings, joints, tracked = [], [], [], [], []
    for step in range(steps):
        t = step * dt - settle_before
        t_plan = float(np.clip(t, plan.t[0], plan.t[-1]))
        data.mocap_pos[0] = [np.interp(t_plan, plan.t, plan.base_position[:, i]) for i in range(3)]
        data.mocap_quat[0] = slerp(t_plan).as_quat(scalar_first=True)
        sample = min(int(np.floor(max(t, 0.0) * stream.rate + 1e-9)), len(stream.t) - 1)
        limit = speed[sample] * dt
        goal = goal + np.clip(goals_joint[sample] - goal, -limit, limit)
        for k in (0, 1):
            data.ctrl[actuators[k]] = goal[k]
        mujoco.mj_step(model, data)
        times.append(t)
        positions.append(data.xpos[item].copy())
        # MuJoCo reports what the parent exerts on the sensor body; the plan's convention is the
        # load the stick below exerts: the opposite sign.
        readings.append(
            [
                -np.concatenate([data.sensordata[a : a + 3], data.sensordata[b : b + 3]])
                for a, b in sensors
            ]
        )
        joints.append([[data.qpos[a] for a in adr] for adr in joint_adr])
        tracked.append(goal.copy())
    return SimRun(
        times=np.array(times),
        item_positions=np.array(positions),
        item_quaternion=data.xquat[item].copy(),
        wrenches=np.array(readings),
        joints=np.array(joints),
        goals=np.array(tracked),
        timestep=dt,
    )
