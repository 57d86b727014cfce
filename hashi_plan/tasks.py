"""Task files (``scenarios/tasks/*.toml``): an item, its pose on the support, the task options.

Schema ``hashi-task/1``::

    schema = "hashi-task/1"
    kind = "grasp"                      # the primitive to plan
    item = "grape"                      # a name from scenarios/items/, or a path to an item file
    description = "..."
    [pose]
    item_yaw = { value = 90.0, unit = "deg" }        # optional; default: narrow side across
    support_height = { value = 0.0, unit = "mm" }
    [options]                           # any GraspOptions field; lengths with units
    transport = true
    rotate = false
    solver = "ipopt"
    friction_margin = 1.5
    lift = { value = 30.0, unit = "mm" }
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hashi_plan._data import data_dir
from hashi_plan._toml import quantity, read_toml
from hashi_plan.errors import ConfigError
from hashi_plan.items import Item, load_item
from hashi_plan.primitives.grasp.problem import GraspOptions

SCHEMA = "hashi-task/1"
KINDS = ("grasp",)


@dataclass(frozen=True)
class Task:
    """A planning task.

    Attributes:
        name: file stem.
        kind: the primitive, one of :data:`KINDS`.
        item: the item.
        options: the grasp options, pose included.
        description: one line.
    """

    name: str
    kind: str
    item: Item
    options: GraspOptions
    description: str = ""


def tasks_dir() -> Path:
    """The shipped task folder, ``scenarios/tasks/``."""
    return data_dir("scenarios") / "tasks"


def load_task(path: str | Path) -> Task:
    """Read a task file (a path, or a name in ``scenarios/tasks/``).

    Raises:
        ConfigError: missing or malformed file, unknown kind, item or option.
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
    kind = doc.get("kind")
    if kind not in KINDS:
        raise ConfigError(f"{candidate}: kind {kind!r}; valid kinds: {KINDS}")
    item_ref = doc.get("item")
    if not isinstance(item_ref, str):
        raise ConfigError(f"{candidate}: item must name an item")
    item_path = candidate.parent / item_ref
    item = load_item(item_path if item_path.suffix == ".toml" else item_ref)
    fields = {f.name for f in dataclasses.fields(GraspOptions)}
    values: dict[str, Any] = {}
    for key, value in {**doc.get("pose", {}), **doc.get("options", {})}.items():
        if key not in fields:
            raise ConfigError(f"{candidate}: unknown option {key!r}; valid: {sorted(fields)}")
        values[key] = _value(candidate, key, value)
    return Task(candidate.stem, kind, item, GraspOptions(**values), str(doc.get("description", "")))


def _value(path: Path, key: str, value: Any) -> Any:
    if isinstance(value, dict) and {"value", "unit"} <= value.keys():
        return quantity(path, key, value, source=False)[0]
    return value
