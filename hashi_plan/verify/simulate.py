"""Execute a plan's servo commands open-loop in MuJoCo and judge the outcome.

The servo stream is the plan's commanded joints sampled at the bus rate (zero-order hold), each
goal moving toward its command no faster than the servo's rated speed; the base follows the
plan's base trajectory. Nothing reads the simulated state back into the commands: a plan that
only works with feedback fails here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from hashi_plan.plan.schema import Plan
from hashi_plan.robot.configuration import actuated_configuration, close_loops, joint_index
from hashi_plan.robot.model import Robot
from hashi_plan.verify.scene import ServoModel, VerificationScene, build_scene


@dataclass(frozen=True)
class VerifyOptions:
    """Verification settings.

    Attributes:
        bus_rate: servo command rate [Hz].
        settle_before: simulated time before the plan starts, item resting [s].
        settle_after: simulated time after the plan ends, commands held [s].
        drop_distance: the item counts as dropped once this far from its planned position [m].
        position_tolerance: final position error allowed [m].
        orientation_tolerance: final orientation error allowed [rad].
        sensor_filter: window of the moving average applied to the simulated F/T readings before
            the limit check [s] (the contact solver's single-step spikes are not loads).
        servo: the simulated servos and mechanism.
    """

    bus_rate: float = 100.0
    settle_before: float = 0.2
    settle_after: float = 0.3
    drop_distance: float = 0.02
    position_tolerance: float = 0.005
    orientation_tolerance: float = np.radians(10.0)
    sensor_filter: float = 0.01
    servo: ServoModel = field(default_factory=ServoModel)


@dataclass(frozen=True)
class Verification:
    """Outcome of a simulated plan.

    Attributes:
        passed: not dropped, final pose within tolerance, sensor wrench within limits.
        dropped: the item left the grasp (farther than ``drop_distance`` from the plan).
        position_error: final item position error [m].
        orientation_error: final item orientation error [rad].
        peak_wrench: per stick, the largest filtered |reading| per axis (force [N], torque [N m]).
        wrench_limits: (force, torque) limits per axis.
        reasons: why it failed (empty when it passed).
        times: simulated times of the records [s]; item_positions: item positions then [m];
        wrenches: filtered sensor readings, ``(2, T, 6)``.
    """

    passed: bool
    dropped: bool
    position_error: float
    orientation_error: float
    peak_wrench: NDArray[np.float64]
    wrench_limits: tuple[float, float]
    reasons: tuple[str, ...]
    times: NDArray[np.float64]
    item_positions: NDArray[np.float64]
    wrenches: NDArray[np.float64]


def initial_qpos(robot: Robot, scene: VerificationScene, plan: Plan) -> NDArray[np.float64]:
    """The scene's ``qpos`` at the plan's first knot: loops closed by Pinocchio, item at rest."""
    import mujoco

    model = scene.model
    joints = np.array([plan.sticks[k].joints[0] for k in (0, 1)])
    closed = close_loops(robot, actuated_configuration(robot, joints))
    qpos = np.zeros(model.nq)
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            adr = model.jnt_qposadr[j]
            item = name == "item_free"
            qpos[adr : adr + 3] = plan.object_position[0] if item else plan.base_position[0]
            qpos[adr + 3 : adr + 7] = plan.object_quaternion[0] if item else plan.base_quaternion[0]
        elif name.endswith("_sock"):
            continue  # the compliant socks start unloaded
        else:
            qpos[model.jnt_qposadr[j]] = closed.q[joint_index(robot, name)]
    return qpos


def verify_plan(robot: Robot, plan: Plan, options: VerifyOptions | None = None) -> Verification:
    """Run ``plan`` open-loop in MuJoCo and judge it (see :class:`Verification`)."""
    import mujoco

    options = options or VerifyOptions()
    scene = build_scene(robot, plan, options.servo)
    model = scene.model
    data = mujoco.MjData(model)
    data.qpos[:] = initial_qpos(robot, scene, plan)
    mujoco.mj_forward(model, data)

    base_slerp = Slerp(plan.t, Rotation.from_quat(plan.base_quaternion, scalar_first=True))
    actuator_ids = [[model.actuator(n).id for n in names] for names in scene.actuators]
    sensor_ids = [[model.sensor(n).id for n in names] for names in scene.sensors]
    speeds = _servo_speeds(robot)
    goal = np.array([plan.sticks[k].joints[0] for k in (0, 1)])
    item_id = model.body(scene.item_body).id
    dt = model.opt.timestep
    t_end = plan.t[-1] + options.settle_after
    n_steps = round((t_end + options.settle_before) / dt)
    times, positions, readings = [], [], []
    for step in range(n_steps):
        t = step * dt - options.settle_before
        t_plan = float(np.clip(t, plan.t[0], plan.t[-1]))
        data.mocap_pos[0] = [np.interp(t_plan, plan.t, plan.base_position[:, i]) for i in range(3)]
        data.mocap_quat[0] = base_slerp(t_plan).as_quat(scalar_first=True)
        t_bus = np.floor(t_plan * options.bus_rate) / options.bus_rate
        for k in (0, 1):
            command = np.array(
                [np.interp(t_bus, plan.t, plan.sticks[k].joints[:, i]) for i in range(3)]
            )
            step_limit = speeds * dt
            goal[k] = goal[k] + np.clip(command - goal[k], -step_limit, step_limit)
            data.ctrl[actuator_ids[k]] = goal[k]
        mujoco.mj_step(model, data)
        times.append(t)
        positions.append(data.xpos[item_id].copy())
        reading = []
        for k in (0, 1):
            force = data.sensordata[model.sensor_adr[sensor_ids[k][0]] :][:3]
            torque = data.sensordata[model.sensor_adr[sensor_ids[k][1]] :][:3]
            # MuJoCo reports what the parent exerts on the sensor body; the plan's convention
            # is the load the stick below exerts: the opposite sign.
            reading.append(-np.concatenate([force, torque]))
        readings.append(reading)
    return _judge(
        plan, options, np.array(times), np.array(positions), np.array(readings), data, item_id
    )


def _servo_speeds(robot: Robot) -> NDArray[np.float64]:
    g = robot.geometry
    return np.array([g.platform_speed, g.horn_servo_speed, g.horn_servo_speed])


def _judge(plan, options, times, positions, readings, data, item_id) -> Verification:
    planned = np.column_stack(
        [
            np.interp(np.clip(times, plan.t[0], plan.t[-1]), plan.t, plan.object_position[:, i])
            for i in range(3)
        ]
    )
    distance = np.linalg.norm(positions - planned, axis=1)
    dropped = bool(np.any(distance[times >= 0] > options.drop_distance))
    position_error = float(distance[-1])
    final_planned = Rotation.from_quat(plan.object_quaternion[-1], scalar_first=True)
    final_sim = Rotation.from_quat(data.xquat[item_id], scalar_first=True)
    orientation_error = float((final_sim * final_planned.inv()).magnitude())
    window = max(1, round(options.sensor_filter / (times[1] - times[0])))
    kernel = np.ones(window) / window
    wrenches = np.stack(
        [
            np.column_stack([np.convolve(readings[:, k, i], kernel, mode="same") for i in range(6)])
            for k in (0, 1)
        ]
    )
    active = times >= 0
    peak = np.max(np.abs(wrenches[:, active, :]), axis=1)
    limits = (plan.limits["sensor_force"], plan.limits["sensor_torque"])
    reasons = []
    if dropped:
        first = float(times[np.argmax((distance > options.drop_distance) & (times >= 0))])
        reasons.append(
            f"item dropped at t = {first:.2f} s ({options.drop_distance * 1e3:g} mm "
            "from its planned position)"
        )
    if position_error > options.position_tolerance:
        reasons.append(
            f"final position off by {position_error * 1e3:.1f} mm "
            f"(tolerance {options.position_tolerance * 1e3:g} mm)"
        )
    if orientation_error > options.orientation_tolerance:
        reasons.append(
            f"final orientation off by {np.degrees(orientation_error):.1f} deg "
            f"(tolerance {np.degrees(options.orientation_tolerance):g} deg)"
        )
    for k in (0, 1):
        if np.any(peak[k, :3] > limits[0]) or np.any(peak[k, 3:] > limits[1]):
            reasons.append(
                f"stick {k} sensor wrench {np.round(peak[k], 4).tolist()} beyond "
                f"+-{limits[0]:g} N / +-{limits[1]:g} N m"
            )
    return Verification(
        passed=not reasons,
        dropped=dropped,
        position_error=position_error,
        orientation_error=orientation_error,
        peak_wrench=peak,
        wrench_limits=limits,
        reasons=tuple(reasons),
        times=times,
        item_positions=positions,
        wrenches=wrenches,
    )
