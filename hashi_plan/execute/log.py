"""Execution logs (schema ``hashi-log/1``): what was commanded and what happened, per bus sample.

Keys: ``schema``; ``backend`` (``"sim"`` or ``"dynamixel"``); ``task``; ``rate`` [Hz]; ``ids``;
``t`` [s]; ``goal`` [tick] ``(N, 6)``; ``present`` [tick] ``(n, 6)`` (read back, or the
simulated joints converted to ticks); ``wrench`` (sim only: the F/T readings, ``(N, 2, 6)``,
[N, N m]); ``outcome`` {``completed``, ``fault``, ``fault_sample``, ``tracking_error`` [tick]
per servo, ``peak_wrench``}. Written atomically; the plan file of the run sits beside it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hashi_plan._io import atomic_write_text

SCHEMA = "hashi-log/1"


def save_log(path: str | Path, document: dict[str, Any]) -> Path:
    """Write an execution log atomically."""
    return atomic_write_text(path, json.dumps({"schema": SCHEMA, **document}))


def load_log(path: str | Path) -> dict[str, Any]:
    """Read an execution log and check its schema.

    Raises:
        ConfigError: not an execution log.
    """
    from hashi_plan.errors import ConfigError

    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ConfigError(f"cannot read execution log {path}: {err}") from err
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise ConfigError(f"{path}: not an execution log (schema {SCHEMA!r})")
    return doc
