"""Execute a plan's servo commands open-loop in MuJoCo and judge the outcome.

The servo stream is the one the real servos would get: the plan's commanded joints sampled at
the bus rate as goal ticks with profile velocities (zero-order hold); the base follows the
plan's base trajectory. Nothing reads the simulated state back into the commands: a plan that
only works with feedback fails here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError
from hashi_plan.execute.stream import ServoStream, build_stream
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot
from hashi_plan.sim.run import FIXTURE_CHECK_STEPS, execute_stream_sim
from hashi_plan.sim.scene import ServoModel

#: Counts of the F/T sensor's converter over its full range, -limit to +limit per axis (10-bit;
#: hardware-facts.md): one count is 48.8 mN of force and 0.244 mN m of torque.
SENSOR_COUNTS = 2**10


@dataclass(frozen=True)
class VerifyOptions:
    """Verification settings.

    Attributes:
        bus_rate: servo command rate [Hz].
        settle_before: simulated time before the plan starts, item resting [s].
        settle_after: simulated time after the plan ends, commands held [s].
        drop_distance: the item counts as dropped once this far from its planned position [m].
        position_tolerance: final position error allowed [m]; ``None``: by the plan's kind,
            10 mm for a flip, else 5 mm.
        orientation_tolerance: final orientation error allowed [rad]; ``None``: 20 degrees
            for a flip, else 10 degrees.
        sensor_filter: window of the moving average applied to the simulated F/T readings before
            the limit check [s] (the contact solver's single-step spikes are not loads).
        sensor_tolerance: how far a filtered reading may lie beyond a sensor limit and pass
            [counts of the sensor's resolution, :data:`SENSOR_COUNTS` over the full range]. The
            default, half a count, is the least excess the real sensor resolves: a plan that
            rides a limit exactly reads a few uN m either side of it in the simulation.
        servo: the simulated servos and mechanism.
    """

    bus_rate: float = 100.0
    settle_before: float = 0.2
    settle_after: float = 0.3
    drop_distance: float = 0.02
    position_tolerance: float | None = None
    orientation_tolerance: float | None = None
    sensor_filter: float = 0.01
    sensor_tolerance: float = 0.5
    servo: ServoModel = field(default_factory=ServoModel)


@dataclass(frozen=True)
class Verification:
    """Outcome of a simulated plan.

    Attributes:
        passed: not dropped, final pose within tolerance, sensor wrench within limits, and
            no stick touched a container's walls or a rack's rails.
        dropped: the item left the grasp (farther than ``drop_distance`` from the plan).
        position_error: final item position error [m].
        orientation_error: final item orientation error [rad].
        peak_wrench: per stick, the largest filtered |reading| per axis (force [N], torque [N m]).
        wrench_limits: (force, torque) limits per axis [N, N m].
        wrench_allowed: (force, torque) per axis the verdict allows: the limits plus
            ``sensor_tolerance`` counts [N, N m].
        reasons: why it failed (empty when it passed).
        times: simulated times of the records [s]; item_positions: item positions then [m];
        wrenches: filtered sensor readings, ``(2, T, 6)``.
        run: the simulation itself (:class:`hashi_plan.sim.run.SimRun`).
    """

    passed: bool
    dropped: bool
    position_error: float
    orientation_error: float
    peak_wrench: NDArray[np.float64]
    wrench_limits: tuple[float, float]
    wrench_allowed: tuple[float, float]
    reasons: tuple[str, ...]
    times: NDArray[np.float64]
    item_positions: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    run: object = None


def verify_plan(
    robot: Robot,
    plan: Plan,
    options: VerifyOptions | None = None,
    *,
    stream: ServoStream | None = None,
) -> Verification:
    """Run ``plan``'s servo stream open-loop in MuJoCo and judge it (see :class:`Verification`).

    The stream is the one that would go to the servos (:func:`hashi_plan.execute.build_stream`
    at ``options.bus_rate``, or ``stream`` if given: the one a run then sends), executed by
    the simulation backend (:func:`hashi_plan.sim.run.execute_stream_sim`).
    """
    options = options or VerifyOptions()
    if not (np.isfinite(options.sensor_tolerance) and options.sensor_tolerance >= 0.0):
        raise InputError(
            f"sensor_tolerance {options.sensor_tolerance!r} counts: must be finite and >= 0"
        )
    flip = plan.kind == "flip"
    if options.position_tolerance is None:
        options = dataclasses.replace(options, position_tolerance=0.010 if flip else 0.005)
    if options.orientation_tolerance is None:
        tolerance = np.radians(20.0 if flip else 10.0)
        options = dataclasses.replace(options, orientation_tolerance=tolerance)
    run = execute_stream_sim(
        robot,
        plan,
        build_stream(robot, plan, options.bus_rate) if stream is None else stream,
        servo=options.servo,
        settle_before=options.settle_before,
        settle_after=options.settle_after,
    )
    verdict = _judge(
        plan, options, run.times, run.item_positions, run.wrenches, run.item_quaternion
    )
    if run.fixture_contacts is not None and run.fixture_contacts.size:
        what = "rack's rails" if "rack" in plan.limits else "container's walls"
        reason = (
            f"a stick touched the {what} from t = {run.fixture_contacts[0]:.2f} s (for "
            f"{run.fixture_contacts.size * FIXTURE_CHECK_STEPS * run.timestep:.3f} s; the plan "
            "keeps every part of the sticks off them)"
        )
        verdict = dataclasses.replace(verdict, passed=False, reasons=(*verdict.reasons, reason))
    return dataclasses.replace(verdict, run=run)


def filtered(readings: NDArray[np.float64], times: NDArray[np.float64], window: float):
    """Simulated F/T readings ``(T, 2, 6)`` averaged over ``window`` [s] about each step
    (``times`` evenly spaced) [N, N m]: the contact solver's single-step spikes are not
    loads."""
    steps = max(1, round(window / (times[1] - times[0])))
    kernel = np.ones(steps) / steps
    return np.stack(
        [
            np.column_stack([np.convolve(readings[:, k, i], kernel, mode="same") for i in range(6)])
            for k in (0, 1)
        ],
        axis=1,
    )


def _judge(plan, options, times, positions, readings, final_quaternion) -> Verification:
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
    final_sim = Rotation.from_quat(final_quaternion, scalar_first=True)
    orientation_error = float((final_sim * final_planned.inv()).magnitude())
    wrenches = np.transpose(filtered(readings, times, options.sensor_filter), (1, 0, 2))
    active = times >= 0
    peak = np.max(np.abs(wrenches[:, active, :]), axis=1)
    limits = (plan.limits["sensor_force"], plan.limits["sensor_torque"])
    # a count is the measuring range over the sensor's resolution (a plan beyond the range
    # records the range beside its limit; an older file's limit is its range)
    ranges = (
        plan.limits.get("sensor_force_range", limits[0]),
        plan.limits.get("sensor_torque_range", limits[1]),
    )
    allowed = tuple(
        limit + span * 2.0 * options.sensor_tolerance / SENSOR_COUNTS
        for limit, span in zip(limits, ranges, strict=True)
    )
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
        if np.any(peak[k, :3] > allowed[0]) or np.any(peak[k, 3:] > allowed[1]):
            reasons.append(
                f"stick {k} sensor wrench {np.round(peak[k], 5).tolist()} beyond "
                f"+-{limits[0]:g} N / +-{limits[1]:g} N m by more than "
                f"{options.sensor_tolerance:g} counts of the sensor (allowed {allowed[0]:.5g} N / "
                f"{allowed[1]:.5g} N m)"
            )
    return Verification(
        passed=not reasons,
        dropped=dropped,
        position_error=position_error,
        orientation_error=orientation_error,
        peak_wrench=peak,
        wrench_limits=limits,
        wrench_allowed=allowed,
        reasons=tuple(reasons),
        times=times,
        item_positions=positions,
        wrenches=wrenches,
    )
