"""The simulation backend: a servo stream executed in MuJoCo, headless.

The same scene as :mod:`hashi_plan.verify` (the loop-closed gripper welded to the arm, the item,
the support, position servos, F/T sensors), stepped at 2 kHz: the near-rigid contacts and
loops a squeeze needs have a 2 ms time constant, which MuJoCo needs at least two steps to
resolve (at 1 kHz the grip is lost). Each bus sample's goal ticks are decoded to joint
values and held for one bus period; every servo moves toward its goal no faster than the
sample's profile velocity, as a Dynamixel in velocity-based profile mode does. Nothing reads the
simulated state back into the commands, so every control and arm pose is known before the first
step and the whole run is one call of MuJoCo's ``rollout`` (no Python between steps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator
from scipy.spatial.transform import Rotation, RotationSpline

from hashi_plan.execute.report import ExecutionReport
from hashi_plan.execute.stream import VELOCITY_UNIT, ServoStream
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot
from hashi_plan.robot.servos import ROLES
from hashi_plan.sim.scene import ServoModel, build_scene
from hashi_plan.sim.stepper import addresses, control_spec, records, start_state


@dataclass(frozen=True)
class SimRun:
    """What the simulation recorded, one row per step.

    Attributes:
        times: [s] (negative while settling before the plan starts).
        item_positions: item centre [m], ``(T, 3)``.
        item_quaternion: the item's final orientation (w, x, y, z).
        item_quaternions: the item's orientation (w, x, y, z), ``(T, 4)``.
        wrenches: F/T readings, plan convention (load below the sensor, sensor frame),
            ``(T, 2, 6)`` [N, N m].
        squeeze: the normal force of each sock's contacts (its touch sensor), ``(T, 2)`` [N].
        joints: actuated joint positions (travel, pitch, yaw) per stick, ``(T, 2, 3)``.
        goals: the joint goals the servos were tracking, ``(T, 2, 3)``.
        timestep: simulation step [s].
        fixture_contacts: the times at which a stick touched a container's walls or a
            rack's rails [s], checked every :data:`FIXTURE_CHECK_STEPS` steps (empty: never;
            ``None``: the scene has none).
    """

    times: NDArray[np.float64]
    item_positions: NDArray[np.float64]
    item_quaternion: NDArray[np.float64]
    item_quaternions: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    joints: NDArray[np.float64]
    goals: NDArray[np.float64]
    timestep: float
    squeeze: NDArray[np.float64] | None = None
    fixture_contacts: NDArray[np.float64] | None = None


def arm_path(plan: Plan, times: NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray]:
    """Where the arm holds the gripper at ``times`` [s]: positions [m] ``(T, 3)`` and
    quaternions (w, x, y, z) ``(T, 4)``, world.

    The path through the plan's knots is smooth, as a real arm's is: a monotone cubic in
    position (C1, no overshoot between knots) and a cubic rotation spline (C2). Joined by
    straight lines and slerps, its velocity would jump at every knot, each jump an impulse on
    the held item that no plan has.
    """
    position = PchipInterpolator(plan.t, plan.base_position, axis=0)(times)
    rotations = Rotation.from_quat(plan.base_quaternion, scalar_first=True)
    quaternion = RotationSpline(plan.t, rotations)(times).as_quat(scalar_first=True)
    return position, quaternion


@dataclass(frozen=True)
class Schedule:
    """What a run of a stream does at each simulation step, known before the first.

    Attributes:
        times: the steps' times [s] (negative while settling), ``(T,)``.
        sample: the bus sample each step executes, ``(T,)``.
        goals: each sample's goal joints, decoded from its ticks, ``(N, 2, 3)``.
        speed: each sample's joint speed limit from its profile velocities, ``(N, 2, 3)``
            [m/s, rad/s].
        arm_position, arm_quaternion: the arm's pose at each step, ``(T, 3)``, ``(T, 4)``.
    """

    times: NDArray[np.float64]
    sample: NDArray[np.int_]
    goals: NDArray[np.float64]
    speed: NDArray[np.float64]
    arm_position: NDArray[np.float64]
    arm_quaternion: NDArray[np.float64]


def schedule(
    robot: Robot,
    plan: Plan,
    stream: ServoStream,
    dt: float,
    settle_before: float = 0.2,
    settle_after: float = 0.3,
) -> Schedule:
    """The :class:`Schedule` of ``stream`` (built from ``plan``) at steps of ``dt`` [s]."""
    goals = np.stack(
        [robot.ticks_to_joints(k, stream.goal[:, 3 * k : 3 * k + 3]) for k in (0, 1)], axis=1
    )
    # profile velocity -> joint speed: ticks/s over ticks per joint unit
    per_unit = np.array([[robot.servos.servo(k, r).ticks_per_unit for r in ROLES] for k in (0, 1)])
    ticks_per_s = stream.profile_velocity * VELOCITY_UNIT / 60.0 * robot.servos.ticks_per_revolution
    speed = ticks_per_s.reshape(-1, 2, 3) / per_unit
    steps = round((plan.t[-1] + settle_after + settle_before) / dt)
    times = np.arange(steps) * dt - settle_before
    position, quaternion = arm_path(plan, np.clip(times, plan.t[0], plan.t[-1]))
    sample = np.minimum(
        np.floor(np.maximum(times, 0.0) * stream.rate + 1e-9).astype(int), len(stream.t) - 1
    )
    return Schedule(times, sample, goals, speed, position, quaternion)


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
    from mujoco import rollout

    scene = build_scene(robot, plan, servo or ServoModel())
    model, where = scene.model, addresses(scene)
    data, initial = start_state(robot, scene, plan)
    dt = model.opt.timestep
    plan_of = schedule(robot, plan, stream, dt, settle_before, settle_after)
    times, steps = plan_of.times, len(plan_of.times)
    arm_position, arm_quaternion = plan_of.arm_position, plan_of.arm_quaternion
    # The servos' profile-velocity limit on the goal does not depend on the simulated state
    # (nothing is fed back), so the tracked goal is computed for all steps before stepping.
    tracked = rate_limited(plan_of.goals, plan_of.speed * dt, plan_of.sample, plan_of.goals[0])
    ctrl = np.zeros((steps, model.nu))
    for stick in (0, 1):
        ctrl[:, where.actuators[stick]] = tracked[:, stick]
    # Stepped inside MuJoCo's rollout (C++, no Python per step).
    control = np.concatenate([ctrl, arm_position, arm_quaternion], axis=1)
    state, sensordata = rollout.rollout(
        model, data, initial, control[None], control_spec=control_spec(), nstep=steps
    )
    recorded = records(model, where, state[0], sensordata[0])
    quaternions = recorded.item_quaternions
    return SimRun(
        times=times,
        item_positions=recorded.item_positions,
        item_quaternion=quaternions[-1] / np.linalg.norm(quaternions[-1]),
        item_quaternions=quaternions,
        wrenches=recorded.wrenches,
        joints=recorded.joints,
        goals=tracked,
        timestep=dt,
        squeeze=recorded.squeeze,
        fixture_contacts=fixture_contacts(scene, state[0], times),
    )


#: How often a run is searched for a stick touching a fixture [steps] (2 ms at 2 kHz; each
#: search costs about 0.3 ms of MuJoCo's collision detection, so a 3.4 s grasp from a box
#: spends 0.5 s on it beside the simulation's 0.3 s; a touch shorter than 2 ms is a graze the
#: plan's 2 mm margin already stands off).
FIXTURE_CHECK_STEPS = 4


def fixture_contacts(scene, states: np.ndarray, times: np.ndarray) -> np.ndarray | None:
    """The times [s] at which any part of a stick (its rod, platform, horns, linkages, or its
    sock) is in contact with one of ``scene``'s fixtures, from the rollout's full physics
    ``states`` (``(T, ...)``) recomputed by MuJoCo's collision detection every
    :data:`FIXTURE_CHECK_STEPS` steps; ``None`` for a scene without fixtures. (A touch sensor
    would not tell a stick's contact from the item's resting on a rail.)"""
    import mujoco

    if not scene.fixtures:
        return None
    model = scene.model
    fixtures = {model.geom(name).id for name in scene.fixtures}
    item = model.body(scene.item_body).id
    sticks = {
        g for g in range(model.ngeom) if model.geom_bodyid[g] not in (0, item) and g not in fixtures
    }
    data = mujoco.MjData(model)
    physics = mujoco.mjtState.mjSTATE_FULLPHYSICS
    touched = []
    for k in range(0, len(states), FIXTURE_CHECK_STEPS):
        mujoco.mj_setState(model, data, states[k], physics)
        mujoco.mj_kinematics(model, data)  # the geoms' poses, then their contacts: no more
        mujoco.mj_collision(model, data)
        for contact in data.contact[: data.ncon]:
            pair = {int(contact.geom1), int(contact.geom2)}
            if pair & fixtures and pair & sticks and contact.dist < 0.0:
                touched.append(times[k])
                break
    return np.asarray(touched)


def sim_report(
    robot: Robot,
    stream: ServoStream,
    run: SimRun,
    commanded: NDArray[np.int64] | None = None,
) -> ExecutionReport:
    """The simulated run of ``stream`` as the report a bus backend gives: per bus sample the
    last simulation step of its period, the joints as ticks, the F/T readings and the item's
    pose; the peak readings over the executed motion (from the plan's start). ``commanded``:
    the goals a closed loop wrote per sample [tick] ``(N, 6)``, if not the stream's."""
    index = np.searchsorted(run.times, stream.t, side="right") - 1
    present = np.concatenate(
        [robot.joints_to_ticks(k, run.joints[index, k]) for k in (0, 1)], axis=1
    )
    return ExecutionReport(
        completed=True,
        fault=None,
        fault_sample=None,
        sent=len(stream.t),
        present=present,
        tracking_error=np.max(
            np.abs(present - (stream.goal if commanded is None else commanded)), axis=0
        ),
        ids=stream.ids,
        wrench=run.wrenches[index],
        item_position=run.item_positions[index],
        item_quaternion=run.item_quaternions[index],
        peak_wrench=np.max(np.abs(run.wrenches[run.times >= 0]), axis=0),
        commanded=commanded,
    )


def rate_limited(
    targets: NDArray, limits: NDArray, sample: NDArray[np.int_], start: NDArray
) -> NDArray:
    """The servos' goal per step: toward ``targets[sample[i]]`` by at most ``limits[sample[i]]``
    a step from the previous step's value.

    Within one bus sample the target and the step limit are constant, so after ``n`` steps of
    it the value is ``v0 + clip(target - v0, -n limit, n limit)`` exactly: one vector
    operation per sample, not per step.
    """
    out = np.empty((len(sample), *targets.shape[1:]))
    value = np.array(start, dtype=float)
    bounds = np.flatnonzero(np.diff(sample)) + 1
    for first, last in zip(np.r_[0, bounds], np.r_[bounds, len(sample)], strict=True):
        k = sample[first]
        reach = np.arange(1, last - first + 1)[:, None, None] * limits[k]
        out[first:last] = value + np.clip(targets[k] - value, -reach, reach)
        value = out[last - 1]
    return out
