"""The plan file: schema ``hashi-plan/1``, JSON, world frame, SI units, K time points.

Top-level keys (arrays have K rows, one per time point):

- ``schema`` ``"hashi-plan/1"``; ``kind`` (``"grasp"``, ...); ``frame`` (a reminder: world, z up).
- ``t`` [s]; ``phases`` (phase name per time point, one of
  :data:`hashi_plan.plan.phases.PHASES`).
- ``base``: ``position`` [m], ``quaternion_wxyz`` — the gripper frame (top of the base plate, z
  toward the tips) in the world — and, optionally, ``acceleration`` [m/s^2] (by default the
  item's: it moves with the gripper, or the gripper is at rest while it moves in the hand).
- ``object``: ``position`` [m] and ``quaternion_wxyz`` of the item's centre of mass frame, its
  ``velocity`` [m/s], ``acceleration`` [m/s^2], ``angular_velocity`` [rad/s] and
  ``angular_acceleration`` [rad/s^2] (world).
- ``support_force``: force of the support on the item [N] (world); ``support_point``: where
  it acts [m] (world; optional, by default the point half the item's height below its centre,
  as for an item resting upright); ``support_torque``: the support's moment beyond that of
  its force there [N m] (world; optional, zero by default: a turning push's friction about
  the vertical).
- ``sticks``: two entries, each with ``joints`` {``platform`` [m], ``pitch``, ``yaw`` [rad]} (the
  commanded joint values), ``ticks`` {``linear``, ``pitch``, ``yaw``}, ``tip`` [m] (sock sphere
  centre, commanded: rigid kinematics), ``contact`` {``active``, ``point`` (where the force acts
  on the item: its surface point dented by ``f_n / contact_stiffness``) [m], ``surface_point``
  (the undeformed item surface point) [m], ``normal`` (unit, into the
  item), ``force`` (applied by the stick on the item) [N], ``torsion`` (about the normal)
  [N m]}, and ``sensor``
  {``origin`` [m], ``quaternion_wxyz``, ``wrench`` [N, N m] (force then torque, in the sensor
  frame: the load on the stick below the sensor about the sensor origin)}.
- ``geometry``: ``profile``, ``l_c``, ``l_j``, ``l_p``, ``l_y``, ``servo_offset``,
  ``sock_radius``, ``ft_sensor_offset``, ``rod_mass``, ``rod_centre`` [m, kg], ``tip_stiffness``
  (the rod's bending stiffness at the tip) [N/m], and ``sticks``
  (two entries: ``pivot_in_gripper`` 4x4 transform of the stick's pivot frame at zero travel, and
  ``axes`` {``pitch``, ``yaw``}), and ``calibration`` (``null``, or per calibrated stick the
  ``data_sha256`` and ``date`` of its fit).
- ``item``: all its parameters (``name``, ``shape``, ``dimensions`` [m], ``mass`` [kg],
  ``inertia`` [kg m^2], ``friction``, ``support_friction``, ``torsional_friction`` [m],
  ``contact_stiffness`` [N/m], ``damage_force`` [N], ``axis``).
- ``limits``: every value the planner enforced (``sensor_force`` and ``sensor_torque`` the
  sensor bounds it kept [N, N m] per axis, ``sensor_force_range`` and ``sensor_torque_range``
  the sensors' measuring ranges, beyond which readings saturate; for a grasp in a container,
  ``container``: its ``inner`` width and depth, ``height``, ``wall`` thickness [m], ``centre``
  (world x, y) [m] and the ``margin`` the sticks kept from its walls and rim [m]; for a grasp
  on a rack, ``rack``: its ``slot`` width, rails' ``height``, ``rail_width`` and ``length``,
  the slot's ``centre`` (world x, y) and the ``margin`` [m]; for a lift, ``shelf``: the
  ``stick`` that carries the item on its shaft, the contact's distance ``along`` the rod
  from the tip and the item's ``near`` side's [m]); ``solver``:
  ``name``, ``status``,
  ``iterations``, ``solve_time_s`` (wall time of the solve, CasADi's setup of the solver,
  about a second, included; ``benchmarks/`` time solves apart from it), and for a grasp
  ``start`` (``cold``, or seeded from a previous plan's ``solution`` or ``states``; after
  failed attempts, each with its status, then the one that solved, e.g. ``cold failed
  (Maximum_Iterations_Exceeded), then cold (line search)``) and the
  NLP vectors ``nlp_x``, ``nlp_lam_g`` a later warm start takes; for a roll, the (last)
  stroke's, repeated under ``roll``, with the grasp's under ``grasp``; for a flip, the flip's,
  repeated under ``flip``; ``options``: the planner options.

:func:`hashi_plan.plan.check.check_plan` re-checks every constraint from these keys alone.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hashi_plan._io import atomic_write_text
from hashi_plan.errors import PlanFileError
from hashi_plan.plan.phases import PHASES, phase_mask, unknown_phases

SCHEMA = "hashi-plan/1"


@dataclass(frozen=True)
class StickTrajectory:
    """One stick over the plan (world frame unless stated). Arrays have K rows.

    Attributes:
        joints: commanded (travel [m], pitch [rad], yaw [rad]), ``(K, 3)``.
        ticks: goal positions (linear, pitch, yaw), ``(K, 3)`` int.
        tip: sock sphere centre [m].
        contact_active: whether the stick touches the item, ``(K,)``.
        contact_point: where the force acts: the sock's touching point, ``tip + r_sock n`` [m].
        contact_surface_point: the undeformed item surface point of the contact [m]; an active
            contact is pushed in from it by ``f_n / contact_stiffness`` along the normal.
        contact_normal: unit normal into the item.
        contact_force: force applied by the stick on the item [N].
        contact_torsion: moment about the normal applied by the stick [N m], ``(K,)``.
        sensor_origin: F/T sensor origin [m].
        sensor_quaternion: sensor frame orientation (w, x, y, z).
        sensor_wrench: (force [N], torque [N m]) in the sensor frame, ``(K, 6)``.
    """

    joints: NDArray[np.float64]
    ticks: NDArray[np.int64]
    tip: NDArray[np.float64]
    contact_active: NDArray[np.bool_]
    contact_point: NDArray[np.float64]
    contact_surface_point: NDArray[np.float64]
    contact_normal: NDArray[np.float64]
    contact_force: NDArray[np.float64]
    contact_torsion: NDArray[np.float64]
    sensor_origin: NDArray[np.float64]
    sensor_quaternion: NDArray[np.float64]
    sensor_wrench: NDArray[np.float64]


@dataclass(frozen=True)
class Plan:
    """A planned trajectory; see the module docstring for the meaning of each field."""

    kind: str
    t: NDArray[np.float64]
    phases: tuple[str, ...]
    base_position: NDArray[np.float64]
    base_quaternion: NDArray[np.float64]
    object_position: NDArray[np.float64]
    object_quaternion: NDArray[np.float64]
    object_velocity: NDArray[np.float64]
    object_acceleration: NDArray[np.float64]
    object_angular_velocity: NDArray[np.float64]
    object_angular_acceleration: NDArray[np.float64]
    support_force: NDArray[np.float64]
    sticks: tuple[StickTrajectory, StickTrajectory]
    geometry: dict[str, Any]
    item: dict[str, Any]
    limits: dict[str, Any]
    solver: dict[str, Any]
    options: dict[str, Any]
    support_point: NDArray[np.float64] | None = None
    base_acceleration: NDArray[np.float64] | None = None
    support_torque: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        for name in ("support_point", "base_acceleration", "support_torque"):
            value = getattr(self, name)
            if value is not None and np.shape(value) != (len(self.t), 3):
                raise PlanFileError(
                    f"{name} has shape {np.shape(value)}, expected {(len(self.t), 3)}"
                )

    @property
    def knots(self) -> int:
        """Number of time points K."""
        return len(self.t)

    @property
    def peak_squeeze(self) -> float:
        """The largest normal force either contact puts on the item over the plan [N]."""
        return max(
            float(np.max(np.einsum("ki,ki->k", s.contact_force, s.contact_normal)))
            for s in self.sticks
        )

    @property
    def peak_sensor_torque(self) -> float:
        """The largest torque component either F/T sensor reads over the plan [N m]."""
        return max(float(np.max(np.abs(s.sensor_wrench[:, 3:]))) for s in self.sticks)

    @property
    def support_points(self) -> NDArray[np.float64]:
        """Where the support force acts, world [m], ``(K, 3)``: the stored points, or half
        the item's height below its centre (an item resting upright)."""
        if self.support_point is not None:
            return self.support_point
        below = np.array([0.0, 0.0, 0.5 * self.item["dimensions"][2]])
        return self.object_position - below

    @property
    def support_torques(self) -> NDArray[np.float64]:
        """The support's moment beyond its force's at its point, world [N m], ``(K, 3)``: the
        stored one, or zero."""
        if self.support_torque is not None:
            return self.support_torque
        return np.zeros((len(self.t), 3))

    @property
    def base_accelerations(self) -> NDArray[np.float64]:
        """The gripper's acceleration, world [m/s^2], ``(K, 3)``: the stored one, or by default
        the item's (it moves with the gripper), except in the phases where the gripper is at
        rest (:attr:`hashi_plan.plan.phases.Phase.base_at_rest`)."""
        if self.base_acceleration is not None:
            return self.base_acceleration
        at_rest = phase_mask(self.phases, "base_at_rest")
        return np.where(at_rest[:, None], 0.0, self.object_acceleration)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of the plan."""
        sticks = []
        for stick in self.sticks:
            sticks.append(
                {
                    "joints": {k: stick.joints[:, i].tolist() for i, k in enumerate(JOINTS)},
                    "ticks": {k: stick.ticks[:, i].tolist() for i, k in enumerate(TICKS)},
                    "tip": stick.tip.tolist(),
                    "contact": {
                        "active": stick.contact_active.tolist(),
                        "point": stick.contact_point.tolist(),
                        "surface_point": stick.contact_surface_point.tolist(),
                        "normal": stick.contact_normal.tolist(),
                        "force": stick.contact_force.tolist(),
                        "torsion": stick.contact_torsion.tolist(),
                    },
                    "sensor": {
                        "origin": stick.sensor_origin.tolist(),
                        "quaternion_wxyz": stick.sensor_quaternion.tolist(),
                        "wrench": stick.sensor_wrench.tolist(),
                    },
                }
            )
        return {
            "schema": SCHEMA,
            "kind": self.kind,
            "frame": "world, z up; SI units (m, rad, N, N m, s)",
            "t": self.t.tolist(),
            "phases": list(self.phases),
            "base": {
                "position": self.base_position.tolist(),
                "quaternion_wxyz": self.base_quaternion.tolist(),
                **(
                    {}
                    if self.base_acceleration is None
                    else {"acceleration": self.base_acceleration.tolist()}
                ),
            },
            "object": {
                "position": self.object_position.tolist(),
                "quaternion_wxyz": self.object_quaternion.tolist(),
                "velocity": self.object_velocity.tolist(),
                "acceleration": self.object_acceleration.tolist(),
                "angular_velocity": self.object_angular_velocity.tolist(),
                "angular_acceleration": self.object_angular_acceleration.tolist(),
            },
            "support_force": self.support_force.tolist(),
            "support_point": self.support_points.tolist(),
            **(
                {}
                if self.support_torque is None
                else {"support_torque": self.support_torque.tolist()}
            ),
            "sticks": sticks,
            "geometry": self.geometry,
            "item": self.item,
            "limits": self.limits,
            "solver": self.solver,
            "options": self.options,
        }

    def save(self, path: str | Path) -> Path:
        """Write the plan as JSON, atomically (temporary file in the same folder, then rename)."""
        return atomic_write_text(path, json.dumps(self.to_dict(), allow_nan=False))


JOINTS = ("platform", "pitch", "yaw")
TICKS = ("linear", "pitch", "yaw")


def load_plan(path: str | Path) -> Plan:
    """Read and validate a plan file.

    Raises:
        PlanFileError: the file is missing, not JSON, of another schema, or a field is missing,
            has the wrong shape, or holds a non-finite number or a non-unit quaternion/normal.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise PlanFileError(f"plan file not found: {path}") from err
    except json.JSONDecodeError as err:
        raise PlanFileError(f"{path}: not valid JSON: {err}") from err
    return plan_from_dict(doc, str(path))


def plan_from_dict(doc: dict[str, Any], where: str = "plan") -> Plan:
    """Validate a plan document and build the :class:`Plan`."""
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise PlanFileError(f"{where}: schema is {found!r}, expected {SCHEMA!r}")
    t = _array(doc, ("t",), where)
    k = len(t)
    if t.ndim != 1 or k < 2 or np.any(np.diff(t) <= 0):
        raise PlanFileError(f"{where}: t must be an increasing list of at least 2 times")
    get = lambda keys, cols=None, unit=False: _array(doc, keys, where, k, cols, unit)  # noqa: E731
    sticks = []
    for i in range(2):
        s = ("sticks", i)
        sticks.append(
            StickTrajectory(
                joints=np.column_stack([get((*s, "joints", j)) for j in JOINTS]),
                ticks=np.column_stack([get((*s, "ticks", j)) for j in TICKS]).astype(np.int64),
                tip=get((*s, "tip"), 3),
                contact_active=get((*s, "contact", "active")).astype(bool),
                contact_point=get((*s, "contact", "point"), 3),
                contact_surface_point=get((*s, "contact", "surface_point"), 3),
                contact_normal=get((*s, "contact", "normal"), 3, unit=True),
                contact_force=get((*s, "contact", "force"), 3),
                contact_torsion=get((*s, "contact", "torsion")),
                sensor_origin=get((*s, "sensor", "origin"), 3),
                sensor_quaternion=get((*s, "sensor", "quaternion_wxyz"), 4, unit=True),
                sensor_wrench=get((*s, "sensor", "wrench"), 6),
            )
        )
    phases = doc.get("phases")
    if not isinstance(phases, list) or len(phases) != k:
        raise PlanFileError(f"{where}: phases must be a list of {k} names")
    unknown = unknown_phases(str(p) for p in phases)
    if unknown:
        raise PlanFileError(f"{where}: unknown phases {unknown}; valid: {sorted(PHASES)}")
    for key in ("geometry", "item", "limits", "solver", "options"):
        if not isinstance(doc.get(key), dict):
            raise PlanFileError(f"{where}: {key!r} must be an object")
    for key in ("geometry", "item", "limits"):
        _check_numbers(doc[key], key, where)
    _check_stick_records(doc["geometry"], where)
    _check_shelf(doc["limits"], where)
    return Plan(
        kind=str(doc.get("kind", "")),
        t=t,
        phases=tuple(str(p) for p in phases),
        base_position=get(("base", "position"), 3),
        base_quaternion=get(("base", "quaternion_wxyz"), 4, unit=True),
        object_position=get(("object", "position"), 3),
        object_quaternion=get(("object", "quaternion_wxyz"), 4, unit=True),
        object_velocity=get(("object", "velocity"), 3),
        object_acceleration=get(("object", "acceleration"), 3),
        object_angular_velocity=get(("object", "angular_velocity"), 3),
        object_angular_acceleration=get(("object", "angular_acceleration"), 3),
        support_force=get(("support_force",), 3),
        support_point=get(("support_point",), 3) if "support_point" in doc else None,
        support_torque=get(("support_torque",), 3) if "support_torque" in doc else None,
        base_acceleration=(
            get(("base", "acceleration"), 3)
            if isinstance(doc.get("base"), dict) and "acceleration" in doc["base"]
            else None
        ),
        sticks=(sticks[0], sticks[1]),
        geometry=doc["geometry"],
        item=doc["item"],
        limits=doc["limits"],
        solver=doc["solver"],
        options=doc["options"],
    )


#: The shape of each number of the geometry, item and limits records a grasp plan has (a
#: roll's or a flip's limits add their own, checked as numbers of any shape); ``-1``: a
#: non-empty list of any length.
RECORD_SHAPES: dict[str, tuple[int, ...] | int] = {
    **{
        f"geometry.{key}": ()
        for key in [
            "l_c",
            "l_j",
            "l_p",
            "l_y",
            "servo_offset",
            "sock_radius",
            "stick_radius",
            "tip_stiffness",
            "ft_sensor_offset",
            "rod_mass",
            "rod_centre",
        ]
    },
    "item.dimensions": (3,),
    "item.inertia": (3,),
    **{
        f"item.{key}": ()
        for key in [
            "mass",
            "friction",
            "support_friction",
            "torsional_friction",
            "contact_stiffness",
            "damage_force",
        ]
    },
    **{f"limits.{key}": (2, 2) for key in ("travel", "pitch", "yaw")},
    "limits.gravity": (3,),
    "limits.shaft_heights": -1,
    "limits.grasp_shaft_heights": -1,
    "limits.container.inner": (2,),
    "limits.container.centre": (2,),
    **{f"limits.container.{key}": () for key in ("height", "wall", "margin")},
    "limits.rack.centre": (2,),
    **{f"limits.rack.{key}": () for key in ("slot", "height", "rail_width", "length", "margin")},
    **{
        f"limits.{key}": ()
        for key in [
            "sensor_force",
            "sensor_torque",
            "sensor_force_range",
            "sensor_torque_range",
            "friction_margin",
            "damage_force",
            "horn_speed",
            "horn_torque",
            "platform_speed",
            "platform_force",
            "support_height",
            "support_clearance",
            "min_squeeze",
        ]
    },
}

#: The largest magnitude a number of those records may have, in SI units: the largest real
#: one is a leadscrew's 409 600 ticks per metre.
MAGNITUDE = 1e7

#: The fields of the geometry, item and limits records that are not numbers.
TEXT_FIELDS = {
    "geometry.profile": str,
    "item.name": str,
    "item.shape": str,
    "item.axis": str,
}


def _check_numbers(node: Any, name: str, where: str) -> None:
    """Every leaf of a record is a finite number (a bool is not), but its text fields and a
    calibration record (its hashes and dates).

    Raises:
        PlanFileError: naming the first field that is not.
    """
    if name in TEXT_FIELDS:
        if not isinstance(node, TEXT_FIELDS[name]):
            raise PlanFileError(f"{where}: {name} must be text, got {node!r}")
        return
    if name == "geometry.calibration":
        if node is not None and not (
            isinstance(node, dict)
            and all(isinstance(v, dict) and all(isinstance(x, str) for x in v.values())
                    for v in node.values())
        ):  # fmt: skip
            raise PlanFileError(f"{where}: {name} must be null or per stick its fit's record")
        return
    if name in RECORD_SHAPES:
        _check_shape(node, name, RECORD_SHAPES[name], where)
    if isinstance(node, dict):
        for key, value in node.items():
            _check_numbers(value, f"{name}.{key}", where)
    elif isinstance(node, list):
        for i, value in enumerate(node):
            _check_numbers(value, f"{name}[{i}]", where)
    elif isinstance(node, bool) or not isinstance(node, int | float) or not np.isfinite(node):
        raise PlanFileError(f"{where}: {name} must be a finite number, got {node!r}")
    elif abs(node) > MAGNITUDE:
        raise PlanFileError(
            f"{where}: {name} is {node:g}, beyond any quantity of the gripper ({MAGNITUDE:g})"
        )


def _check_shape(node: Any, name: str, shape: tuple[int, ...] | int, where: str) -> None:
    if node is None or isinstance(node, dict | str | bool):
        raise PlanFileError(f"{where}: {name} must be a number or a list of them, got {node!r}")
    try:
        found: Any = np.shape(node)
    except ValueError:  # rows of different lengths
        found = "ragged"
    wanted = shape if shape != -1 else "a non-empty list"
    if shape == -1 and not (isinstance(found, tuple) and len(found) == 1 and found[0] > 0):
        raise PlanFileError(f"{where}: {name} has shape {found}, expected {wanted}")
    if shape != -1 and found != shape:
        raise PlanFileError(f"{where}: {name} has shape {found}, expected {wanted}")


#: The shape of each entry of a stick's geometry record (``geometry.sticks[k]``).
STICK_RECORD = {
    ("pivot_in_gripper",): (4, 4),
    ("axes", "pitch"): (3,),
    ("axes", "yaw"): (3,),
    ("branch",): (),
    ("travel_limits",): (2,),
    **{
        ("horns", horn, key): shape
        for horn in ("pitch", "yaw")
        for key, shape in (
            ("axis_point", (3,)),
            ("axis", (3,)),
            ("zero_dir", (3,)),
            ("length", ()),
            ("lever", ()),
            ("linkage", ()),
            ("branch", ()),
            ("limits", (2,)),
        )
    },
    **{
        ("servos", role, key): ()
        for role in ("linear", "pitch", "yaw")
        for key in ("id", "sign", "zero", "tick_min", "tick_max", "ticks_per_unit")
    },
}


def _check_shelf(limits: dict[str, Any], where: str) -> None:
    """A shelf's record, if any: stick 0 or 1, its contact up the rod before the item's near
    side, both within the rod.

    Raises:
        PlanFileError: naming the entry and its value.
    """
    shelf = limits.get("shelf")
    if shelf is None:
        return
    if not isinstance(shelf, dict) or shelf.get("stick") not in (0, 1):
        raise PlanFileError(f"{where}: limits.shelf.stick must be 0 or 1, got {shelf!r}")
    along, near = shelf.get("along"), shelf.get("near")
    if not (isinstance(along, (int, float)) and isinstance(near, (int, float))):
        raise PlanFileError(f"{where}: limits.shelf needs along and near [m], got {shelf!r}")
    if not 0.0 < along < near:
        raise PlanFileError(
            f"{where}: limits.shelf.along {along!r} m must lie between 0 and near {near!r} m"
        )


def _check_stick_records(geometry: dict[str, Any], where: str) -> None:
    """Both sticks' geometry records have every entry the re-check reads, of its shape.

    Raises:
        PlanFileError: naming the first entry missing or of another shape.
    """
    sticks = geometry.get("sticks")
    if not isinstance(sticks, list) or len(sticks) != 2:
        raise PlanFileError(f"{where}: geometry.sticks must be a list of 2 records")
    for k, record in enumerate(sticks):
        for keys, shape in STICK_RECORD.items():
            node: Any = record
            name = f"geometry.sticks[{k}]." + ".".join(keys)
            for key in keys:
                if not isinstance(node, dict) or key not in node:
                    raise PlanFileError(f"{where}: missing {name}")
                node = node[key]
            _check_shape(node, name, shape, where)


def _array(
    doc: dict[str, Any],
    keys: tuple,
    where: str,
    rows: int | None = None,
    cols: int | None = None,
    unit: bool = False,
) -> NDArray[np.float64]:
    node: Any = doc
    for key in keys:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            raise PlanFileError(f"{where}: missing {'.'.join(map(str, keys))}") from None
    try:
        array = np.asarray(node, dtype=float)
    except (TypeError, ValueError) as err:
        raise PlanFileError(f"{where}: {'.'.join(map(str, keys))} is not numeric") from err
    name = ".".join(map(str, keys))
    shape = (rows,) if cols is None else (rows, cols)
    if rows is not None and array.shape != shape:
        raise PlanFileError(f"{where}: {name} has shape {array.shape}, expected {shape}")
    if not np.all(np.isfinite(array)):
        raise PlanFileError(f"{where}: {name} holds a non-finite number")
    if unit and not np.allclose(np.linalg.norm(array, axis=-1), 1.0, atol=1e-9):
        raise PlanFileError(f"{where}: {name} must hold unit vectors")
    return array
