"""What an execution of a servo stream did, whichever backend ran it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from hashi_plan.control.loop import ControlTrace


@dataclass(frozen=True)
class ExecutionReport:
    """One execution of a servo stream, on the servos or in the simulation.

    Attributes:
        completed: every sample was sent and read back without a fault.
        fault: ``None``, or what stopped the run.
        fault_sample: index of the sample at which it stopped (``None`` if completed).
        fault_servo: the ID of the servo that faulted (no valid answer from it, its error, its
            tracking error), or ``None`` (completed, interrupted, a fault of the whole bus).
        sent: samples whose goals were written.
        present: present positions read back per sample, ``(sent, 6)`` [tick] (the
            simulation's joints converted to ticks).
        tracking_error: largest |goal - present| seen per servo [tick].
        ids: servo IDs, column order.
        homing_offsets: homing offset written per linear servo ID [tick] (empty if not homed).
        repeated: transactions repeated after a lost status packet (a measure of the bus's
            health: 0 on a clean bus, and in the simulation).
        wrench: the F/T readings per sample, ``(sent, 2, 6)`` [N, N m] in the plan's
            convention, where the backend reads them (the simulation), else ``None``.
        item_position, item_quaternion: the item's pose per sample [m], (w, x, y, z), where
            the backend sees it (the simulation), else ``None``.
        peak_wrench: per stick the largest |reading| per axis ``(2, 6)`` over the executed
            motion, with ``wrench``.
        fault_phase: when it stopped: ``"set-up"``, ``"homing"``, ``"moving to the start"``
            or ``"streaming"`` (``None`` if completed).
        interrupted: it stopped because Ctrl-C was pressed.
        control: the closed loop's trace per controlled period, ``None`` open-loop.
        commanded: the goals written per sample, ``(sent, 6)`` [tick], where they are not
            the stream's (the closed loop), else ``None``.
    """

    completed: bool
    fault: str | None
    fault_sample: int | None
    sent: int
    present: NDArray[np.int64] = field(repr=False)
    tracking_error: NDArray[np.int64]
    ids: tuple[int, ...]
    homing_offsets: dict[int, int] = field(default_factory=dict)
    repeated: int = 0
    wrench: NDArray[np.float64] | None = field(default=None, repr=False)
    item_position: NDArray[np.float64] | None = field(default=None, repr=False)
    item_quaternion: NDArray[np.float64] | None = field(default=None, repr=False)
    peak_wrench: NDArray[np.float64] | None = None
    fault_servo: int | None = None
    fault_phase: str | None = None
    interrupted: bool = False
    control: ControlTrace | None = field(default=None, repr=False)
    commanded: NDArray[np.int64] | None = field(default=None, repr=False)

    @classmethod
    def stopped_before_stream(
        cls, ids: tuple[int, ...], fault: str, phase: str, servo: int | None = None
    ) -> ExecutionReport:
        """A run that stopped before its first sample (a bus fault or Ctrl-C in set-up,
        homing or the move to the start)."""
        return cls(
            completed=False,
            fault=fault,
            fault_sample=None,
            sent=0,
            present=np.zeros((0, len(ids)), dtype=np.int64),
            tracking_error=np.zeros(len(ids), dtype=np.int64),
            ids=ids,
            fault_servo=servo,
            fault_phase=phase,
        )

    def outcome(self) -> dict[str, Any]:
        """The execution log's ``outcome`` block (:mod:`hashi_plan.execute.log`)."""
        return {
            "completed": self.completed,
            "fault": self.fault,
            "fault_sample": self.fault_sample,
            "fault_servo": self.fault_servo,
            "fault_phase": self.fault_phase,
            "tracking_error": np.asarray(self.tracking_error).tolist(),
            "peak_wrench": None if self.peak_wrench is None else self.peak_wrench.tolist(),
            "repeated": self.repeated,
        }
