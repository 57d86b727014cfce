"""The robot's geometry, read from ``robots/hashi.toml``.

Every number in the file is a quantity ``{ value, unit, source }``; :func:`load_geometry` converts
it to SI and keeps the provenance, so a user can ask where any number came from
(``geometry.sources["stick_length"]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from hashi_plan._data import data_dir
from hashi_plan._toml import quantity, read_toml
from hashi_plan.errors import ConfigError

SCHEMA = "hashi-robot/1"


def robots_dir() -> Path:
    """Directory holding the shipped robot files (``robots/``)."""
    return data_dir("robots")


@dataclass(frozen=True)
class StickMount:
    """Placement of one stick's pivot frame (at zero travel) in the gripper frame.

    Attributes:
        position: pivot centre in the gripper frame [m].
        yaw: rotation of the pivot frame about the gripper z axis [rad].
    """

    position: tuple[float, float, float]
    yaw: float


@dataclass(frozen=True)
class Geometry:
    """All lengths, limits and masses of one HASHI profile, in SI units.

    Attributes:
        profile: profile name, e.g. ``"paper"``.
        stick_length: l_c, pivot centre to tip [m].
        linkage_length: l_j, M2 linkage between the ball centres [m].
        pitch_horn_length: l_p, pitch horn = backend lever to the pitch linkage [m].
        yaw_horn_length: l_y, yaw horn = backend lever to the yaw linkage [m].
        servo_offset: a, servo axis to pivot in the horn's plane [m].
        pivot_height: pivot centre below the top of the base plate at zero travel [m].
        platform_travel: leadscrew travel [m]; the travel range is [0, platform_travel].
        servo_angle_limit: symmetric software limit of the horn angles [rad].
        pivot_spacing: distance between the two pivots [m] (assumption).
        ft_sensor_offset: F/T sensor origin above the pivot, on the stick axis [m] (assumption).
        sock_radius: outer radius of the silicone sock at the tip [m] (assumption).
        stick_radius: radius of the stick rod [m].
        stick_youngs_modulus: Young's modulus of the rod [Pa].
        horn_servo_speed: no-load speed of the pitch and yaw servos [rad/s].
        horn_servo_torque: stall torque of the pitch and yaw servos [N m].
        linear_servo_speed: no-load speed of the leadscrew servos [rad/s].
        linear_servo_torque: stall torque of the leadscrew servos [N m].
        leadscrew_lead: platform advance per leadscrew revolution [m].
        pitch_servo_side: +1 puts the pitch servo axis at y = +a, -1 at y = -a.
        yaw_servo_side: +1 puts the yaw servo axis at x = +a, -1 at x = -a.
        mounts: the two sticks' pivot frames in the gripper frame.
        masses: link masses [kg] by name, and ``stick_density`` [kg/m^3].
        sources: provenance string of every quantity by name.
    """

    profile: str
    stick_length: float
    linkage_length: float
    pitch_horn_length: float
    yaw_horn_length: float
    servo_offset: float
    pivot_height: float
    platform_travel: float
    servo_angle_limit: float
    pivot_spacing: float
    ft_sensor_offset: float
    sock_radius: float
    stick_radius: float
    stick_youngs_modulus: float
    horn_servo_speed: float
    horn_servo_torque: float
    linear_servo_speed: float
    linear_servo_torque: float
    leadscrew_lead: float
    pitch_servo_side: int
    yaw_servo_side: int
    mounts: tuple[StickMount, StickMount]
    masses: MappingProxyType[str, float] = field(repr=False)
    sources: MappingProxyType[str, str] = field(repr=False)

    @property
    def platform_speed(self) -> float:
        """No-load platform speed: the linear servo's speed through the leadscrew [m/s]."""
        return self.linear_servo_speed * self.leadscrew_lead / (2.0 * math.pi)

    @property
    def platform_force(self) -> float:
        """Platform force at the linear servo's stall torque, ideal leadscrew [N]."""
        return self.linear_servo_torque * 2.0 * math.pi / self.leadscrew_lead


_POSITIVE = (
    "stick_length",
    "linkage_length",
    "pitch_horn_length",
    "yaw_horn_length",
    "servo_offset",
    "pivot_height",
    "platform_travel",
    "pivot_spacing",
    "ft_sensor_offset",
    "sock_radius",
    "stick_radius",
    "stick_youngs_modulus",
    "horn_servo_speed",
    "horn_servo_torque",
    "linear_servo_speed",
    "linear_servo_torque",
    "leadscrew_lead",
)
_MASSES = (
    "ft_sensor_mass",
    "backend_mass",
    "platform_mass",
    "horn_mass",
    "linkage_mass",
    "gimbal_mass",
)


def load_geometry(profile: str | None = None, path: str | Path | None = None) -> Geometry:
    """Read one profile of the robot description.

    Args:
        profile: profile name (``"paper"`` or ``"as_built"`` in the shipped file); ``None`` takes
            the file's ``default_profile``.
        path: robot description file; defaults to the shipped ``robots/hashi.toml``.

    Returns:
        The profile's geometry in SI units.

    Raises:
        ConfigError: the file is missing or malformed, the profile is unknown, or a value is out
            of its physical range (non-positive length, side not +-1, ...).
    """
    path = Path(path) if path is not None else robots_dir() / "hashi.toml"
    doc = read_toml(path, "robot")
    if doc.get("schema") != SCHEMA:
        raise ConfigError(f"{path}: schema is {doc.get('schema')!r}, expected {SCHEMA!r}")
    profiles = doc.get("profiles", {})
    name = profile if profile is not None else doc.get("default_profile", "")
    if name not in profiles:
        raise ConfigError(f"unknown robot profile {name!r}; valid profiles: {sorted(profiles)}")
    entries: dict[str, Any] = dict(doc.get("common", {}))
    entries.update({k: v for k, v in profiles[name].items() if k != "description"})

    values: dict[str, float] = {}
    sources: dict[str, str] = {}
    for key, entry in entries.items():
        values[key], sources[key] = quantity(path, key, entry)

    for key in (*_POSITIVE, "servo_angle_limit", "stick_density", *_MASSES):
        if key not in values:
            raise ConfigError(f"{path}: profile {name!r} lacks {key!r}")
        if not values[key] > 0.0:
            raise ConfigError(f"{path}: {key} must be positive, got {values[key]!r}")
    sides = {k: _side(path, k, values[k]) for k in ("pitch_servo_side", "yaw_servo_side")}

    sticks = doc.get("sticks", {})
    mounts = []
    for index in ("0", "1"):
        if index not in sticks:
            raise ConfigError(f"{path}: missing [sticks.{index}]")
        side, sources[f"stick{index}_side"] = quantity(path, "side", sticks[index].get("side"))
        yaw, sources[f"stick{index}_yaw"] = quantity(
            path, "mount_yaw", sticks[index].get("mount_yaw")
        )
        x = 0.5 * _side(path, "side", side) * values["pivot_spacing"]
        mounts.append(StickMount(position=(x, 0.0, values["pivot_height"]), yaw=yaw))

    return Geometry(
        profile=name,
        **{key: values[key] for key in _POSITIVE},
        servo_angle_limit=values["servo_angle_limit"],
        pitch_servo_side=sides["pitch_servo_side"],
        yaw_servo_side=sides["yaw_servo_side"],
        mounts=(mounts[0], mounts[1]),
        masses=MappingProxyType({k: values[k] for k in (*_MASSES, "stick_density")}),
        sources=MappingProxyType(sources),
    )


def default_profile(path: str | Path | None = None) -> str:
    """The profile a robot description file names as its default."""
    path = Path(path) if path is not None else robots_dir() / "hashi.toml"
    name = read_toml(path, "robot").get("default_profile")
    if not isinstance(name, str):
        raise ConfigError(f"{path}: default_profile must be a profile name, got {name!r}")
    return name


def available_profiles(path: str | Path | None = None) -> tuple[str, ...]:
    """Names of the profiles in a robot description file (the shipped one by default)."""
    path = Path(path) if path is not None else robots_dir() / "hashi.toml"
    return tuple(sorted(read_toml(path, "robot").get("profiles", {})))


def _side(path: Path, key: str, value: float) -> int:
    if value not in (-1.0, 1.0):
        raise ConfigError(f"{path}: {key} must be +1 or -1, got {value!r}")
    return int(value)


def rod_length(geometry: Geometry) -> float:
    """The rod's length as a cantilever [m], from its clamp in the F/T sensor to the tip:
    ``l_c + h_ft``."""
    return geometry.stick_length + geometry.ft_sensor_offset


def tip_bending_stiffness(geometry: Geometry) -> float:
    """Lateral stiffness of the stick tip [N/m]: the rod as a cantilever clamped in the F/T
    sensor, ``3 E I / L^3`` with ``I = pi r^4 / 4`` and ``L`` the :func:`rod_length`."""
    return rod_bending_stiffness(geometry, 0.0)


def rod_bending_stiffness(geometry: Geometry, distance_from_tip: float) -> float:
    """Lateral stiffness of the rod [N/m] under a load at ``distance_from_tip`` [m] up the rod
    (a shaft contact), at that point: the cantilever ``3 E I / x^3`` with ``x`` the load's
    distance from the clamp in the F/T sensor, ``L - distance_from_tip``."""
    inertia = math.pi * geometry.stick_radius**4 / 4.0
    arm = rod_length(geometry) - distance_from_tip
    return 3.0 * geometry.stick_youngs_modulus * inertia / arm**3


def rod_bend_profile(distance_from_tip: float, length: float) -> float:
    """The rod's lateral deflection at ``distance_from_tip`` [m] as a fraction of the tip's,
    for the cantilever of ``length`` [m] (``l_c + h_ft``) clamped in the F/T sensor under a
    tip load: ``y(x) / y(L) = x^2 (3L - x) / (2 L^3)`` with ``x = L - distance`` from the
    clamp."""
    x = length - distance_from_tip
    return x * x * (3.0 * length - x) / (2.0 * length**3)


#: Where the roll's and the flip's rows keep the shaft clear of the item: points on the rod's
#: axis this many sock radii above the tip centre (past the sock, where the rod is bare).
SHAFT_HEIGHTS = (2.0, 4.0)


def in_hand_shaft_points(geometry: Geometry) -> tuple[tuple[float, float], ...]:
    """The in-hand shaft points: (distance above the tip centre [m], the rod's bending there
    as a fraction of the tip's, :func:`rod_bend_profile`) for each of :data:`SHAFT_HEIGHTS`."""
    length = rod_length(geometry)
    return tuple(
        (h * geometry.sock_radius, rod_bend_profile(h * geometry.sock_radius, length))
        for h in SHAFT_HEIGHTS
    )
