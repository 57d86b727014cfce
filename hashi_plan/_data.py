"""Where the shipped data folders (``robots/``, ``scenarios/``) are.

In a source checkout or an editable install they are the top-level folders of the repository;
in a wheel the same files ship as the data packages ``hashi_plan.robots_data`` and
``hashi_plan.scenarios_data`` (see ``pyproject.toml``).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from hashi_plan.errors import ConfigError

_MARKERS = {"robots": "hashi.toml", "scenarios": "items"}


def data_dir(name: str) -> Path:
    """The folder of a shipped data set: ``"robots"`` or ``"scenarios"``."""
    if name not in _MARKERS:
        raise ConfigError(f"unknown data folder {name!r}; valid: {sorted(_MARKERS)}")
    source_tree = Path(__file__).resolve().parents[1] / name
    if (source_tree / _MARKERS[name]).exists():
        return source_tree
    spec = importlib.util.find_spec(f"hashi_plan.{name}_data")
    locations = [] if spec is None else list(spec.submodule_search_locations or [])
    if not locations:
        raise ConfigError(f"the {name} files are not installed (hashi_plan.{name}_data is missing)")
    return Path(locations[0])
