"""Reading the project's TOML files: documents, and quantities ``{ value, unit, source }``.

Every robot, servo, item and task file goes through here, so they share one unit table and one
way of reporting a malformed entry.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from hashi_plan.errors import ConfigError

#: Unit name -> factor to SI. Only the units the files use; anything else is refused.
UNITS: dict[str, float] = {
    "m": 1.0,
    "mm": 1e-3,
    "rad": 1.0,
    "deg": math.pi / 180.0,
    "s": 1.0,
    "kg": 1.0,
    "g": 1e-3,
    "kg/m^3": 1.0,
    "GPa": 1e9,
    "N": 1.0,
    "N/m": 1.0,
    "N/mm": 1e3,
    "N*m": 1.0,
    "rev/min": 2.0 * math.pi / 60.0,
    "1": 1.0,
}


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """Parse a TOML file.

    Raises:
        ConfigError: the file is missing or not valid TOML (``what`` names the kind of file).
    """
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError as err:
        raise ConfigError(f"{what} file not found: {path}") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from err


def quantity(path: Path, key: str, entry: Any, *, source: bool = True) -> tuple[float, str]:
    """A quantity ``{ value, unit[, source] }`` in SI units, and its provenance.

    Args:
        path: the file, for messages.
        key: the entry's name, for messages.
        entry: the parsed table.
        source: whether the entry must state its provenance.

    Raises:
        ConfigError: not a table of that form, an unknown unit, or a non-finite value.
    """
    needed = {"value", "unit", "source"} if source else {"value", "unit"}
    if not isinstance(entry, dict) or not needed <= entry.keys():
        form = "{ value, unit, source }" if source else "{ value, unit }"
        raise ConfigError(f"{path}: {key} must be a table {form}, got {entry!r}")
    unit = entry["unit"]
    if unit not in UNITS:
        raise ConfigError(f"{path}: {key} has unit {unit!r}; valid units: {sorted(UNITS)}")
    value = entry["value"]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{path}: {key} value must be a finite number, got {value!r}")
    return float(value) * UNITS[unit], str(entry.get("source", ""))
