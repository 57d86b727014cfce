"""Servo units: joint values <-> Dynamixel goal positions, from ``robots/servos.toml``.

For each servo, ``ticks = zero + sign * joint * ticks_per_unit`` where the joint is the horn
angle [rad] (position mode, ``ticks_per_unit = 4096 / 2 pi``) or the platform travel [m]
(extended position mode, ``ticks_per_unit = 4096 / lead``). Goal positions are integers; a joint
value is rounded to the nearest tick, and the rounded tick must lie in ``[tick_min, tick_max]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hashi_plan._toml import read_toml
from hashi_plan.errors import ConfigError, InputError, TickLimitError
from hashi_plan.robot.geometry import Geometry, robots_dir

SCHEMA = "hashi-servos/1"
ROLES = ("linear", "pitch", "yaw")
MODES = {"linear": "extended_position", "pitch": "position", "yaw": "position"}


@dataclass(frozen=True)
class Servo:
    """One Dynamixel servo and its joint <-> tick map.

    Attributes:
        stick: which stick (0 or 1).
        role: ``"linear"``, ``"pitch"`` or ``"yaw"``.
        id: Dynamixel bus ID.
        model: servo model name, e.g. ``"XC330-T288"``.
        mode: ``"position"`` or ``"extended_position"``.
        sign: +1 or -1, direction of the ticks relative to the joint.
        zero: tick value at joint value 0.
        tick_min: lowest allowed goal position [tick].
        tick_max: highest allowed goal position [tick].
        ticks_per_unit: ticks per rad (pitch, yaw) or per m (linear).
    """

    stick: int
    role: str
    id: int
    model: str
    mode: str
    sign: int
    zero: int
    tick_min: int
    tick_max: int
    ticks_per_unit: float

    @property
    def joint_limits(self) -> tuple[float, float]:
        """Joint range whose rounded ticks stay within the tick limits [rad or m]."""
        a = (self.tick_min - self.zero) / (self.sign * self.ticks_per_unit)
        b = (self.tick_max - self.zero) / (self.sign * self.ticks_per_unit)
        return (min(a, b), max(a, b))

    def to_ticks(self, joint: ArrayLike) -> NDArray[np.int64]:
        """Joint value(s) [rad or m] -> goal position(s) [tick], rounded to the nearest tick.

        Raises:
            InputError: a value is not finite.
            TickLimitError: a rounded tick lies outside ``[tick_min, tick_max]``.
        """
        joint = np.asarray(joint, dtype=float)
        if not np.all(np.isfinite(joint)):
            raise InputError(f"servo {self.id} ({self.role}): joint values must be finite")
        ticks = np.rint(self.zero + self.sign * self.ticks_per_unit * joint).astype(np.int64)
        self.check_ticks(ticks)
        return ticks

    def to_joint(self, ticks: ArrayLike) -> NDArray[np.float64]:
        """Goal or present position(s) [tick] -> joint value(s) [rad or m].

        Raises:
            InputError: a value is not an integer.
            TickLimitError: a tick lies outside ``[tick_min, tick_max]``.
        """
        raw = np.asarray(ticks)
        if raw.dtype.kind not in "iu":
            as_float = raw.astype(float)
            if not np.all(np.isfinite(as_float)) or np.any(as_float != np.rint(as_float)):
                raise InputError(f"servo {self.id} ({self.role}): ticks must be integers")
        ticks_int = raw.astype(np.int64)
        self.check_ticks(ticks_int)
        return (ticks_int - self.zero) / (self.sign * self.ticks_per_unit)

    def check_ticks(self, ticks: NDArray[np.int64]) -> None:
        """Raise :class:`TickLimitError` naming the first tick outside the limits."""
        bad = (ticks < self.tick_min) | (ticks > self.tick_max)
        if np.any(bad):
            flat = np.flatnonzero(bad.ravel())
            raise TickLimitError(
                f"servo {self.id} ({self.role}, stick {self.stick}) tick",
                ticks.ravel()[flat[0]],
                self.tick_min,
                self.tick_max,
                "tick",
                index=None if ticks.ndim == 0 else int(flat[0]),
                count=flat.size,
            )


@dataclass(frozen=True)
class ServoLayout:
    """The six servos of the gripper, with bus settings.

    Attributes:
        servos: every servo, in file order.
        baud: bus baud rate [bit/s].
        protocol: Dynamixel protocol version.
        ticks_per_revolution: encoder ticks per output revolution.
        lead: leadscrew advance per revolution [m].
    """

    servos: tuple[Servo, ...]
    baud: int
    protocol: float
    ticks_per_revolution: int
    lead: float

    def servo(self, stick: int, role: str) -> Servo:
        """The servo driving ``role`` on ``stick``."""
        for servo in self.servos:
            if servo.stick == stick and servo.role == role:
                return servo
        raise InputError(
            f"no servo for stick {stick!r} role {role!r}; roles: {ROLES}, sticks: 0, 1"
        )

    def joints_to_ticks(self, stick: int, joints: ArrayLike) -> NDArray[np.int64]:
        """Stick joints ``(..., 3)`` = (travel [m], pitch [rad], yaw [rad]) -> ticks ``(..., 3)``
        ordered (linear, pitch, yaw)."""
        q = _last_axis_3(joints, "joints")
        return np.stack(
            [self.servo(stick, r).to_ticks(q[..., i]) for i, r in enumerate(ROLES)], axis=-1
        )

    def ticks_to_joints(self, stick: int, ticks: ArrayLike) -> NDArray[np.float64]:
        """Ticks ``(..., 3)`` ordered (linear, pitch, yaw) -> joints (travel, pitch, yaw)."""
        t = np.asarray(ticks)
        if t.shape[-1:] != (3,):
            raise InputError(f"ticks must have shape (..., 3), got {t.shape}")
        return np.stack(
            [self.servo(stick, r).to_joint(t[..., i]) for i, r in enumerate(ROLES)], axis=-1
        )


def load_servos(geometry: Geometry, path: str | Path | None = None) -> ServoLayout:
    """Read the servo layout (the shipped ``robots/servos.toml`` by default).

    Args:
        geometry: the robot geometry; its leadscrew lead sets the linear axes' ticks per metre.
        path: servo layout file.

    Raises:
        ConfigError: the file is missing, malformed, or a servo entry is inconsistent (duplicate
            ID, unknown role, mode not matching the role, sign not +-1, empty tick range).
    """
    path = Path(path) if path is not None else robots_dir() / "servos.toml"
    doc = read_toml(path, "servo")
    if doc.get("schema") != SCHEMA:
        raise ConfigError(f"{path}: schema is {doc.get('schema')!r}, expected {SCHEMA!r}")
    lead = geometry.leadscrew_lead
    tpr = int(doc.get("ticks_per_revolution", 0))
    if tpr <= 0:
        raise ConfigError(f"{path}: ticks_per_revolution must be a positive integer")
    per_unit = {"linear": tpr / lead, "pitch": tpr / (2.0 * math.pi), "yaw": tpr / (2.0 * math.pi)}

    servos = tuple(_servo(path, entry, per_unit) for entry in doc.get("servo", []))
    ids = [s.id for s in servos]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{path}: duplicate servo IDs in {ids}")
    slots = sorted((s.stick, s.role) for s in servos)
    wanted = sorted((k, r) for k in (0, 1) for r in ROLES)
    if slots != wanted:
        raise ConfigError(
            f"{path}: need exactly one servo per (stick, role) of {wanted}; got {slots}"
        )
    return ServoLayout(
        servos=servos,
        baud=int(doc.get("baud", 57600)),
        protocol=float(doc.get("protocol", 2.0)),
        ticks_per_revolution=tpr,
        lead=lead,
    )


def _servo(path: Path, entry: dict[str, Any], per_unit: dict[str, float]) -> Servo:
    role = entry.get("role")
    if role not in ROLES:
        raise ConfigError(f"{path}: servo role {role!r}; valid roles: {ROLES}")
    if entry.get("mode") != MODES[role]:
        raise ConfigError(f"{path}: servo {entry.get('id')} ({role}) must use mode {MODES[role]!r}")
    if entry.get("sign") not in (-1, 1):
        raise ConfigError(f"{path}: servo {entry.get('id')} sign must be +1 or -1")
    if entry.get("stick") not in (0, 1):
        raise ConfigError(f"{path}: servo {entry.get('id')} stick must be 0 or 1")
    try:
        servo = Servo(
            stick=int(entry["stick"]),
            role=role,
            id=int(entry["id"]),
            model=str(entry["model"]),
            mode=str(entry["mode"]),
            sign=int(entry["sign"]),
            zero=int(entry["zero"]),
            tick_min=int(entry["tick_min"]),
            tick_max=int(entry["tick_max"]),
            ticks_per_unit=per_unit[role],
        )
    except KeyError as err:
        raise ConfigError(f"{path}: servo entry {entry!r} lacks {err.args[0]!r}") from err
    if not servo.tick_min <= servo.zero <= servo.tick_max:
        raise ConfigError(
            f"{path}: servo {servo.id}: zero {servo.zero} is outside its tick limits "
            f"[{servo.tick_min}, {servo.tick_max}]"
        )
    return servo


def _last_axis_3(values: ArrayLike, name: str) -> NDArray[np.float64]:
    array = np.asarray(values, dtype=float)
    if array.shape[-1:] != (3,):
        raise InputError(f"{name} must have shape (..., 3), got {array.shape}")
    return array
