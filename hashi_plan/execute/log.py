"""Execution logs (schema ``hashi-log/1``): what was commanded and what happened, per bus sample.

A log is self-contained, so a run can be played back like a plan (``hashi-plan play``) and
plotted against it (``hashi-plan plot``). JSON keys:

- ``schema`` ``"hashi-log/1"``; ``backend`` (``"sim"`` or ``"dynamixel"``); ``task``;
  ``rate`` [Hz]; ``ids`` (servo IDs, the column order).
- ``t`` [s] ``(N,)``; ``goal`` [tick] ``(N, 6)``; ``present`` [tick] ``(n, 6)``, ``n <= N``:
  read back from the servos, or the simulated joints converted to ticks; a faulted run stops
  early.
- sim only (``null`` otherwise): ``wrench``, the simulated F/T readings ``(N, 2, 6)``
  [N, N m] in the plan's convention; ``item`` {``position`` [m] ``(N, 3)``,
  ``quaternion_wxyz`` ``(N, 4)``}, the item's simulated pose.
- ``outcome`` {``completed``, ``fault``, ``fault_sample``, ``fault_servo`` (the ID of the
  servo that faulted, or ``null``), ``fault_phase`` (``set-up``, ``homing``, ``moving to the
  start``, ``streaming``, or ``null``), ``tracking_error`` [tick] per servo,
  ``peak_wrench`` (sim) [N, N m], ``repeated`` (dynamixel: transactions repeated after a lost
  status packet)}.
- ``control``: the closed loop's trace (``null`` open-loop), one row per controlled period:
  ``t`` [s], ``normal_force`` [N] and ``friction_use`` [1] per contact (``(P, 2)``; a use of
  -1: no positive normal force), ``deficit`` [1], ``target`` squeeze [N], ``press`` [m],
  ``loop_ms`` [ms] (:class:`~hashi_plan.control.trace.ControlTrace`).
- ``plan``: the executed plan's whole document (schema ``hashi-plan/1``).

:func:`replay_log` serves a log's F/T readings as a live sensor's.

Written atomically; loaded with validation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hashi_plan._io import atomic_write_text
from hashi_plan.control.sources import TIMEOUT, RecordedSource
from hashi_plan.control.trace import ControlTrace
from hashi_plan.errors import ConfigError, InputError
from hashi_plan.plan.schema import Plan, PlanFileError, plan_from_dict
from hashi_plan.robot.model import Robot

SCHEMA = "hashi-log/1"
BACKENDS = ("sim", "dynamixel")


@dataclass(frozen=True)
class ExecutionLog:
    """One execution of a plan's servo stream (keys as in the module docstring)."""

    backend: str
    task: str
    rate: float
    ids: tuple[int, ...]
    t: NDArray[np.float64]
    goal: NDArray[np.int64]
    present: NDArray[np.int64]
    outcome: dict[str, Any]
    plan: Plan = field(repr=False)
    wrench: NDArray[np.float64] | None = None
    item_position: NDArray[np.float64] | None = None
    item_quaternion: NDArray[np.float64] | None = None
    control: ControlTrace | None = None

    def executed_joints(self, robot: Robot) -> NDArray[np.float64]:
        """The executed joints (travel [m], pitch, yaw [rad]) per sample and stick,
        ``(n, 2, 3)``, decoded from ``present`` with the robot's servo layout."""
        return np.stack(
            [robot.ticks_to_joints(k, self.present[:, 3 * k : 3 * k + 3]) for k in (0, 1)], axis=1
        )

    def to_dict(self) -> dict[str, Any]:
        def listed(a):
            return None if a is None else a.tolist()

        item = None
        if self.item_position is not None:
            item = {
                "position": listed(self.item_position),
                "quaternion_wxyz": listed(self.item_quaternion),
            }
        return {
            "schema": SCHEMA,
            "backend": self.backend,
            "task": self.task,
            "rate": self.rate,
            "ids": list(self.ids),
            "t": self.t.tolist(),
            "goal": self.goal.tolist(),
            "present": self.present.tolist(),
            "wrench": listed(self.wrench),
            "item": item,
            "outcome": self.outcome,
            "control": None if self.control is None else self.control.to_dict(),
            "plan": self.plan.to_dict(),
        }

    def save(self, path: str | Path) -> Path:
        """Write the log as JSON, atomically."""
        return atomic_write_text(path, json.dumps(self.to_dict(), allow_nan=False))


def load_log(path: str | Path) -> ExecutionLog:
    """Read and validate an execution log.

    Raises:
        ConfigError: not readable, not an execution log, or a field of the wrong shape.
    """
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ConfigError(f"cannot read execution log {path}: {err}") from err
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise ConfigError(f"{path}: not an execution log (schema {SCHEMA!r})")
    if doc.get("backend") not in BACKENDS:
        raise ConfigError(f"{path}: backend {doc.get('backend')!r} is not one of {BACKENDS}")
    try:
        t = _array(doc["t"], (None,), "t")
        n = len(t)
        goal = _array(doc["goal"], (n, 6), "goal").astype(np.int64)
        present = _array(doc["present"], (None, 6), "present").astype(np.int64)
        if len(present) > n:
            raise ConfigError(f"present has {len(present)} rows, more than the {n} samples")
        wrench = None if doc.get("wrench") is None else _array(doc["wrench"], (n, 2, 6), "wrench")
        item = doc.get("item") or {}
        position = quaternion = None
        if item:
            position = _array(item["position"], (n, 3), "item position")
            quaternion = _array(item["quaternion_wxyz"], (n, 4), "item quaternion_wxyz")
        plan = plan_from_dict(doc["plan"], f"{path}: plan")
        control = None if doc.get("control") is None else ControlTrace.from_dict(doc["control"])
        return ExecutionLog(
            backend=doc["backend"],
            task=str(doc.get("task", "")),
            rate=float(doc["rate"]),
            ids=tuple(int(i) for i in doc["ids"]),
            t=t,
            goal=goal,
            present=present,
            outcome=dict(doc["outcome"]),
            plan=plan,
            wrench=wrench,
            item_position=position,
            item_quaternion=quaternion,
            control=control,
        )
    except PlanFileError:
        raise
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from err
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"{path}: malformed execution log: {err!r}") from err


def _array(value: Any, shape: tuple[int | None, ...], name: str) -> NDArray[np.float64]:
    array = np.asarray(value, dtype=float)
    if array.size == 0 and shape[0] is None:  # a run that stopped before its first sample
        array = array.reshape(0, *shape[1:])
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        raise ConfigError(f"{name} has shape {array.shape}, expected {shape}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} holds a non-finite number")
    return array


def replay_log(path: str | Path, timeout: float = TIMEOUT) -> RecordedSource:
    """The F/T readings of an execution log as a source, one sample per bus sample (a
    simulated run's; a Dynamixel run's log has none).

    Raises:
        ConfigError: the log is missing or malformed (:func:`load_log`).
        InputError: it holds no F/T readings.
    """
    log = load_log(path)
    if log.wrench is None:
        raise InputError(f"{path}: a {log.backend} log without F/T readings")
    return RecordedSource(log.t[: len(log.wrench)], log.wrench, timeout)
