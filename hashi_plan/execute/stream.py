"""Servo command streams: a plan resampled at the bus rate, in Dynamixel units, checked.

For each bus sample ``t_k = k / rate`` every servo gets a goal position (the plan's commanded
joint, linearly interpolated, through :mod:`hashi_plan.robot.servos`), and a profile velocity
and acceleration (XC330 manual: velocity-based profile, units of 0.229 rev/min and
214.577 rev/min^2) large enough to finish the step to the next goal within one bus period, so
the motion between samples is smooth and on time. A profile value of 0 means "unlimited" to a
Dynamixel, so the least value written is 1.

Every stream is checked before it is returned: goals within the tick limits, and the speed
each step needs within the servo's rated no-load speed. A violation is a
:class:`StreamLimitError` (speed) or :class:`~hashi_plan.errors.TickLimitError` (ticks) naming
the servo, the sample and the value.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hashi_plan._io import atomic_write_text
from hashi_plan.errors import InputError, StreamLimitError
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.model import Robot
from hashi_plan.robot.servos import ROLES

SCHEMA = "hashi-stream/1"
#: XC330 manual: profile velocity unit [rev/min] and profile acceleration unit [rev/min^2].
VELOCITY_UNIT = 0.229
ACCELERATION_UNIT = 214.577


@dataclass(frozen=True)
class ServoStream:
    """Goal positions and profiles for the six servos at the bus rate.

    Attributes:
        rate: bus rate [Hz].
        t: sample times [s], ``(N,)``.
        ids: Dynamixel IDs, column order of the arrays (stick 0 linear, pitch, yaw, stick 1 ...).
        goal: goal positions [tick], ``(N, 6)``.
        profile_velocity: [0.229 rev/min], ``(N, 6)``, at least 1.
        profile_acceleration: [214.577 rev/min^2], ``(N, 6)``, at least 1.
        joints: the commanded joints behind the goals (SI), ``(N, 6)``.
    """

    rate: float
    t: NDArray[np.float64]
    ids: tuple[int, ...]
    goal: NDArray[np.int64]
    profile_velocity: NDArray[np.int64]
    profile_acceleration: NDArray[np.int64]
    joints: NDArray[np.float64]

    def to_dict(self) -> dict:
        """The JSON document of the stream."""
        return {
            "schema": SCHEMA,
            "rate": self.rate,
            "ids": list(self.ids),
            "units": {
                "goal": "tick",
                "profile_velocity": "0.229 rev/min",
                "profile_acceleration": "214.577 rev/min^2",
            },
            "t": self.t.tolist(),
            "goal": self.goal.tolist(),
            "profile_velocity": self.profile_velocity.tolist(),
            "profile_acceleration": self.profile_acceleration.tolist(),
        }

    def save_json(self, path: str | Path) -> Path:
        """Write the stream as JSON, atomically."""
        return atomic_write_text(path, json.dumps(self.to_dict()))

    def save_csv(self, path: str | Path) -> Path:
        """Write the stream as CSV, atomically: ``t`` then per servo ``id<N>_goal``,
        ``id<N>_velocity``, ``id<N>_acceleration``."""
        rows = [
            ["t"] + [f"id{i}_{c}" for i in self.ids for c in ("goal", "velocity", "acceleration")]
        ]
        for k, t in enumerate(self.t):
            row = [f"{t:.6f}"]
            for j in range(len(self.ids)):
                row += [
                    str(self.goal[k, j]),
                    str(self.profile_velocity[k, j]),
                    str(self.profile_acceleration[k, j]),
                ]
            rows.append(row)
        text = io.StringIO()
        csv.writer(text).writerows(rows)
        return atomic_write_text(path, text.getvalue())


def build_stream(robot: Robot, plan: Plan, rate: float = 100.0) -> ServoStream:
    """Resample ``plan`` at ``rate`` and convert to checked Dynamixel commands.

    Raises:
        InputError: a non-positive rate.
        StreamLimitError: a goal outside the tick limits, or a step faster than the servo.
    """
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"bus rate must be positive, got {rate}")
    t = np.arange(0.0, plan.t[-1] + 0.5 / rate, 1.0 / rate)
    t = t[t <= plan.t[-1] + 1e-12]
    columns, ids, goals, speeds_limit, per_rev = [], [], [], [], []
    for stick in (0, 1):
        joints = plan.sticks[stick].joints
        for column, role in enumerate(ROLES):
            servo = robot.servos.servo(stick, role)
            values = np.interp(t, plan.t, joints[:, column])
            columns.append(values)
            ids.append(servo.id)
            goals.append(servo.to_ticks(values))  # raises on a tick beyond the limits
            rated = (
                robot.geometry.linear_servo_speed
                if role == "linear"
                else robot.geometry.horn_servo_speed
            )
            speeds_limit.append(rated / (2 * np.pi) * 60.0)  # [rev/min]
            per_rev.append(robot.servos.ticks_per_revolution)
    goal = np.stack(goals, axis=1)
    dt = 1.0 / rate
    # Speed each step needs to arrive in one period, and the change of that speed.
    step_rpm = np.abs(np.diff(goal, axis=0, append=goal[-1:])) / np.array(per_rev) / dt * 60.0
    for j, limit in enumerate(speeds_limit):
        too_fast = step_rpm[:, j] > limit
        if np.any(too_fast):
            k = int(np.argmax(too_fast))
            raise StreamLimitError(
                f"servo {ids[j]} speed at sample {k} (t = {t[k]:.3f} s)",
                step_rpm[k, j],
                0.0,
                limit,
                "rev/min",
                index=k,
                count=int(too_fast.sum()),
            )
    velocity = np.maximum(1, np.ceil(step_rpm / VELOCITY_UNIT)).astype(np.int64)
    accel_rpm2 = np.abs(np.diff(step_rpm, axis=0, prepend=step_rpm[:1])) / dt * 60.0
    acceleration = np.maximum(1, np.ceil(accel_rpm2 / ACCELERATION_UNIT)).astype(np.int64)
    return ServoStream(rate, t, tuple(ids), goal, velocity, acceleration, np.stack(columns, axis=1))
