"""Task files (``scenarios/tasks/*.toml``): a primitive, an item, its pose on the support, the
options.

Schema ``hashi-task/1``::

    schema = "hashi-task/1"
    kind = "grasp"                      # a primitive of hashi_plan.primitives.registry
    item = "grape"                      # a name from scenarios/items/, or a path to an item file
    description = "..."
    [pose]
    item_yaw = { value = 90.0, unit = "deg" }        # optional; default: narrow side across
    support_height = { value = 0.0, unit = "mm" }
    [options]                           # any GraspOptions field (the grasp); lengths with units
    transport = true
    friction_margin = 1.5
    lift = { value = 30.0, unit = "mm" }
    [roll]                              # kind = "roll": the turn, and any RollOptions field
    angle = { value = 30.0, unit = "deg" }
    axis = "z"
    duration = 2.0
    [flip]                              # kind = "flip": any FlipOptions field
    end = "place"
    [container]                         # optional (a grasp): the box the item sits in
    width = { value = 40.0, unit = "mm" }            # inner size along world x, y
    depth = { value = 40.0, unit = "mm" }
    height = { value = 30.0, unit = "mm" }           # walls above the support
    wall = { value = 2.0, unit = "mm" }              # optional: thickness (default 2 mm)
    x = { value = 0.0, unit = "mm" }                 # optional: its centre (default the item's)
    y = { value = 0.0, unit = "mm" }
    margin = { value = 2.0, unit = "mm" }            # optional: the sticks' clearance
    [rack]                              # optional (a grasp): two rails along x the item rests on
    slot = { value = 20.0, unit = "mm" }             # the gap between them
    height = { value = 25.0, unit = "mm" }           # their height over the floor
    # optional: rail_width (10 mm), length (80 mm), x, y (the slot's centre), margin (2 mm)

Angles and lengths carry their units; the library gets SI (radians, metres).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hashi_plan._data import data_dir
from hashi_plan._toml import quantity, read_toml
from hashi_plan.container import DEFAULT_MARGIN, DEFAULT_WALL, Container
from hashi_plan.errors import ConfigError, InputError
from hashi_plan.items import Item, item_from_doc, load_item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.registry import PRIMITIVES, primitive
from hashi_plan.rack import Rack
from hashi_plan.robot.model import Robot

SCHEMA = "hashi-task/1"


@dataclass(frozen=True)
class Task:
    """A planning task.

    Attributes:
        name: file stem.
        kind: the primitive (:data:`~hashi_plan.primitives.registry.PRIMITIVES`).
        item: the item.
        options: the primitive's options (``GraspOptions`` for a grasp, else the primitive's,
            whose ``grasp`` holds the pose and the grasp's options).
        request: what the primitive takes beside them (a roll's ``angle`` [rad], ``axis``).
        description: one line.
    """

    name: str
    kind: str
    item: Item
    options: Any
    request: dict[str, Any] = field(default_factory=dict)
    description: str = ""

    def plan(self, robot: Robot) -> Plan:
        """Plan this task for ``robot``."""
        return primitive(self.kind).plan(robot, self.item, self.options, **self.request)


def tasks_dir() -> Path:
    """The shipped task folder, ``scenarios/tasks/``."""
    return data_dir("scenarios") / "tasks"


def load_task(path: str | Path) -> Task:
    """Read a task file (a path, or a name in ``scenarios/tasks/``).

    Raises:
        ConfigError: missing or malformed file, unknown kind, item or option, an option of
            the wrong type, a request missing.
    """
    candidate = Path(path)
    if not candidate.is_file():
        candidate = tasks_dir() / f"{path}.toml"
    if not candidate.is_file():
        names = sorted(p.stem for p in tasks_dir().glob("*.toml"))
        raise ConfigError(f"no task file {str(path)!r}; shipped tasks: {names}")
    doc = read_toml(candidate, "task")
    if doc.get("schema") != SCHEMA:
        raise ConfigError(f"{candidate}: schema is {doc.get('schema')!r}, expected {SCHEMA!r}")
    return task_from_doc(doc, str(candidate), name=candidate.stem, folder=candidate.parent)


def task_from_doc(
    doc: dict[str, Any], where: str, *, name: str = "", folder: Path | None = None
) -> Task:
    """A task from a parsed document of the task file's form (its ``schema`` not checked):
    a task file's, or one line of a batch of requests (:mod:`hashi_plan.batch`), whose
    ``item`` may also be a table (:func:`~hashi_plan.items.item_from_doc`).

    Args:
        doc: the document.
        where: where it comes from, for messages (a path, ``"requests.jsonl line 3"``).
        name: the task's name.
        folder: where an item file the task names relatively lies.

    Raises:
        ConfigError: as :func:`load_task`.
    """
    path = Path(where)
    kind = doc.get("kind")
    if kind not in PRIMITIVES:
        raise ConfigError(f"{where}: kind {kind!r}; valid kinds: {sorted(PRIMITIVES)}")
    item_ref = doc.get("item")
    if isinstance(item_ref, dict):
        item = item_from_doc(item_ref, where)
    elif isinstance(item_ref, str):
        item_path = (folder or Path.cwd()) / item_ref
        item = load_item(item_path if item_path.suffix == ".toml" else item_ref)
    else:
        raise ConfigError(f"{where}: item must name an item")
    sections = {key: doc.get(key, {}) for key in ("pose", "options", kind)}
    for key, section in sections.items():
        if not isinstance(section, dict):
            raise ConfigError(f"{where}: [{key}] must be a table, got {section!r}")
    grasp = _options(path, GraspOptions, {**sections["pose"], **sections["options"]})
    for fixture in FIXTURE_KEYS:
        if fixture in doc:
            grasp = dataclasses.replace(grasp, **{fixture: _fixture(path, fixture, doc[fixture])})
    options, request = grasp, {}
    spec = PRIMITIVES[kind]
    if spec.options is not GraspOptions:
        own = dict(sections[kind])
        for field_name, unit in spec.request:
            if field_name not in own:
                raise ConfigError(f"{where}: a {kind} task needs [{kind}] {field_name} ({unit})")
            request[field_name] = _value(path, field_name, own.pop(field_name))
        options = _options(path, spec.options, own, grasp=grasp)
    description = str(doc.get("description", ""))
    return Task(name, kind, item, options, request, description)


#: A task's ``[container]`` and ``[rack]`` tables: the keys each must have, and the optional
#: ones with their defaults [m].
FIXTURE_KEYS = {
    "container": (
        ("width", "depth", "height"),
        {"wall": DEFAULT_WALL, "x": 0.0, "y": 0.0, "margin": DEFAULT_MARGIN},
    ),
    "rack": (
        ("slot", "height"),
        {"rail_width": 0.010, "length": 0.080, "x": 0.0, "y": 0.0, "margin": DEFAULT_MARGIN},
    ),
}


def _fixture(path: Path, kind: str, table: Any) -> Container | Rack:
    """A task's ``[container]`` or ``[rack]`` table, every length with its unit, as a
    :class:`~hashi_plan.container.Container` or :class:`~hashi_plan.rack.Rack` (SI).

    Raises:
        ConfigError: not a table, a key missing or unknown, a value without its unit or out of
            its range.
    """
    needed, optional = FIXTURE_KEYS[kind]
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [{kind}] must be a table, got {table!r}")
    unknown = sorted(set(table) - set(needed) - set(optional))
    missing = [key for key in needed if key not in table]
    if unknown or missing:
        raise ConfigError(
            f"{path}: [{kind}] needs {list(needed)} and may have {sorted(optional)}; unknown "
            f"{unknown}, missing {missing}"
        )
    v = {**optional}
    for key, entry in table.items():
        v[key] = quantity(path, f"{kind}.{key}", entry, source=False)[0]
    centre = (v.pop("x"), v.pop("y"))
    try:
        if kind == "container":
            return Container(
                inner=(v["width"], v["depth"]),
                height=v["height"],
                wall=v["wall"],
                centre=centre,
                margin=v["margin"],
            )
        return Rack(**v, centre=centre)
    except InputError as err:
        raise ConfigError(f"{path}: {err}") from err


def _options(path: Path, cls: type, values: dict, **given: Any) -> Any:
    """``cls(**values, **given)``, each value converted from its units and of its field's
    type."""
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name not in given}
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key not in fields:
            raise ConfigError(f"{path}: unknown option {key!r}; valid: {sorted(fields)}")
        out[key] = _typed(path, key, _value(path, key, value), fields[key])
    return cls(**out, **given)


def _typed(path: Path, key: str, value: Any, spec: dataclasses.Field) -> Any:
    """``value`` if it has the type of the field's default (an int for a float, a number for
    an optional float), else a ConfigError naming it."""
    default = spec.default if spec.default is not dataclasses.MISSING else spec.default_factory()
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int | float) or default is None:
        ok = number
    else:
        ok = isinstance(value, type(default))
    if not ok:
        wanted = "a number" if default is None else type(default).__name__
        raise ConfigError(f"{path}: option {key} = {value!r} must be {wanted}")
    return float(value) if isinstance(default, float) else value


def _value(path: Path, key: str, value: Any) -> Any:
    if isinstance(value, dict) and {"value", "unit"} <= value.keys():
        return quantity(path, key, value, source=False)[0]
    return value
