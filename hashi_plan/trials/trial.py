"""One trial: a plan from the belief, run in MuJoCo on a drawn world, judged.

The protocols are the paper's (:data:`PROTOCOLS`): ``lift`` (25 cm), ``transport`` (lift 25
cm, three 20 cm cycles at 0.2 m/s), ``rotate`` (the transport with the 90 degree turns about
Y and Z). The controller is ``open`` in this increment: the servos follow the plan's stream,
nothing reads the sensors back (the closed loop comes next, on the same trials).

A trial's verdicts, from the simulation of the true world:

- **dropped**: the item farther than :data:`DROP_DISTANCE` from where the plan has it, at
  some time from the plan's start on (when, and in which phase of the plan); **held**: not;
- **damaged**: a sock's contacts pressed the item harder than its damage force (their normal
  force, MuJoCo's touch sensor on each sock);
- **sensor over**: a true F/T reading beyond the measuring range (the converter saturates).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hashi_plan.execute.stream import ServoStream
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.grasp.problem import GraspOptions
from hashi_plan.robot.model import Robot
from hashi_plan.sim.run import execute_stream_sim
from hashi_plan.trials.draws import TrialDraw, true_plan
from hashi_plan.trials.sensor import SensorModel

#: The paper's protocols as grasp options.
PROTOCOLS = {
    "lift": GraspOptions(lift=0.25, lift_time=2.0),
    "transport": GraspOptions(transport=True),
    "rotate": GraspOptions(transport=True, rotate=True),
}
#: How far the item may be from its planned position and count as held [m].
DROP_DISTANCE = 0.02


@dataclass(frozen=True)
class TrialResult:
    """What became of one trial.

    Attributes:
        draw: its world.
        held: the item stayed with the plan to the end.
        dropped_at: when it left [s] (``None`` if held); dropped_phase: the plan's phase then.
        damaged: the peak squeeze passed the item's damage force.
        sensor_over: a true reading passed the sensors' measuring range.
        peak_squeeze: the larger sock's peak normal force [N].
        peak_reading: the largest reported F/T reading per axis over both sensors, ``(6,)``
            [N, N m] (what a controller would have seen).
    """

    draw: TrialDraw
    held: bool
    dropped_at: float | None
    dropped_phase: str | None
    damaged: bool
    sensor_over: bool
    peak_squeeze: float
    peak_reading: tuple[float, ...]

    def to_record(self) -> dict:
        """The trial as JSON."""
        record = dataclasses.asdict(self)
        record["draw"]["offset"] = list(self.draw.offset)
        record["peak_reading"] = list(self.peak_reading)
        return record


def run_trial(
    robot: Robot,
    plan: Plan,
    stream: ServoStream,
    draw: TrialDraw,
    sensor: SensorModel | None = None,
) -> TrialResult:
    """Run ``stream`` (of ``plan``) open-loop in MuJoCo on the world of ``draw``."""
    sensor = sensor or SensorModel()
    run = execute_stream_sim(robot, true_plan(plan, draw), stream)
    active = run.times >= 0.0
    planned = np.column_stack(
        [
            np.interp(np.clip(run.times, plan.t[0], plan.t[-1]), plan.t, plan.object_position[:, i])
            for i in range(3)
        ]
    )
    away = (np.linalg.norm(run.item_positions - planned, axis=1) > DROP_DISTANCE) & active
    dropped_at = float(run.times[np.argmax(away)]) if np.any(away) else None
    phase = None
    if dropped_at is not None:
        knot = int(np.searchsorted(plan.t, dropped_at, side="right")) - 1
        phase = plan.phases[min(max(knot, 0), len(plan.phases) - 1)]
    peak = float(np.max(run.squeeze[active])) if np.any(active) else 0.0
    readings = [
        sensor.read(run.times[active], run.wrenches[active, k], draw.seed + k)[1] for k in (0, 1)
    ]
    seen = np.max(np.abs(np.concatenate(readings)), axis=0)
    return TrialResult(
        draw=draw,
        held=dropped_at is None,
        dropped_at=dropped_at,
        dropped_phase=phase,
        damaged=peak > plan.item["damage_force"],
        sensor_over=sensor.over_range(run.wrenches[active]),
        peak_squeeze=peak,
        peak_reading=tuple(float(v) for v in seen),
    )
