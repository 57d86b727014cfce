"""The closed loop's record of a run, one row per controlled period, and its re-plans: what
the run log keeps (:mod:`hashi_plan.execute.log`'s ``control`` block) and ``hashi-plan
plot`` draws."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: The block's keys and each row's shape after the period axis.
FIELDS = {
    "t": (),
    "normal_force": (2,),
    "friction_use": (2,),
    "deficit": (),
    "target": (),
    "press": (),
    "allowance": (),
    "loop_ms": (),
    "wrench": (2, 6),
}


@dataclass(frozen=True)
class Replan:
    """One re-plan of the rest of the motion (:mod:`~hashi_plan.control.replan`).

    Attributes:
        requested: when the loop asked for it, the stream's clock [s].
        applied: from when the loop followed it [s]; ``None``: not followed (refused).
        mass: the belief's mass it planned with [kg].
        friction: the belief's friction it planned with [1] (before the margin).
        margin: the friction margin it planned with [1].
        squeeze: the new plan's squeeze at the lift [N]; ``None`` if refused.
        solve_s: the re-plan's time, solve and tables [s].
        reason: why it was refused (``""`` if it was not).
    """

    requested: float
    applied: float | None
    mass: float
    friction: float
    margin: float
    squeeze: float | None
    solve_s: float
    reason: str = ""

    def to_dict(self) -> dict:
        """The run log's record of it."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ControlTrace:
    """What the loop did, one row per controlled period.

    Attributes:
        t: the period's start, the stream's clock [s], ``(P,)``.
        normal_force: each contact's estimated normal force [N], ``(P, 2)``.
        friction_use: each contact's estimated ``|f_t| / (mu f_n)`` [1], ``(P, 2)``.
        deficit: the carried-load deficit [1], ``(P,)``.
        target: the squeeze target [N], ``(P,)``.
        press: the commanded press depth [m], ``(P,)``.
        allowance: the squeeze a press could add with the sensors within their headroom
            over the knots just ahead [N], ``(P,)``.
        loop_ms: the loop's compute time [ms], ``(P,)``.
        wrench: the F/T readings it acted on, each sensor's mean over the period (force then
            torque, sensor frame, plan convention) [N, N m], ``(P, 2, 6)``.
        replans: the re-plans it asked for, in order.
    """

    t: FloatArray
    normal_force: FloatArray
    friction_use: FloatArray
    deficit: FloatArray
    target: FloatArray
    press: FloatArray
    allowance: FloatArray
    loop_ms: FloatArray
    wrench: FloatArray
    replans: tuple[Replan, ...] = ()

    def to_dict(self) -> dict:
        """The execution log's ``control`` block (:mod:`hashi_plan.execute.log`)."""
        use = np.where(np.isfinite(self.friction_use), self.friction_use, -1.0)
        return {
            "t": self.t.tolist(),
            "normal_force": self.normal_force.tolist(),
            "friction_use": use.tolist(),  # -1: no positive normal force to count against
            "deficit": self.deficit.tolist(),
            "target": self.target.tolist(),
            "press": self.press.tolist(),
            "allowance": self.allowance.tolist(),
            "loop_ms": self.loop_ms.tolist(),
            "wrench": self.wrench.tolist(),
            "replans": [r.to_dict() for r in self.replans],
        }

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> ControlTrace:
        """The trace of a log's ``control`` block (:meth:`to_dict`'s).

        Raises:
            ValueError: a key missing, a row of the wrong shape, rows of unequal counts, or a
                re-plan's record without its fields. (A log from before re-planning has
                none.)
        """
        arrays = {}
        for name, shape in FIELDS.items():
            array = np.asarray(doc[name], dtype=float)
            if array.size == 0:
                array = array.reshape(0, *shape)
            if array.shape[1:] != shape:
                raise ValueError(f"control {name} has rows of shape {array.shape[1:]}, not {shape}")
            arrays[name] = array
        counts = {len(a) for a in arrays.values()}
        if len(counts) != 1:
            raise ValueError(f"control block's fields have unequal row counts {sorted(counts)}")
        use = arrays["friction_use"]
        arrays["friction_use"] = np.where(use < 0.0, np.inf, use)
        names = [f.name for f in dataclasses.fields(Replan)]
        replans = []
        for record in doc.get("replans", []):
            if not isinstance(record, dict) or sorted(record) != sorted(names):
                raise ValueError(f"control replans: a record needs exactly the keys {names}")
            replans.append(Replan(**record))
        return cls(**arrays, replans=tuple(replans))
