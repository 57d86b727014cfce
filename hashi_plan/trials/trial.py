"""One trial: a plan from the belief, run in MuJoCo on a drawn world, judged.

The protocols are the paper's (:data:`PROTOCOLS`): ``lift`` (25 cm), ``transport`` (lift 25
cm, three 20 cm cycles at 0.2 m/s), ``rotate`` (the transport with the 90 degree turns about
Y and Z). The controller is ``open`` (the servos follow the plan's stream, nothing reads the sensors
back), ``closed`` (the squeeze controller of :mod:`hashi_plan.control.squeeze` presses the
tips deeper when the grasp slips, on the same draws) or ``replan`` (the same, re-planning the
rest of the motion when its estimates of the mass or the friction move the belief:
:mod:`hashi_plan.control.replan`).

A trial's verdicts, from the simulation of the true world:

- **dropped**: the item farther than :data:`DROP_DISTANCE` from where the plan has it, at
  some time from the plan's start on (when, and in which phase of the plan); **held**: not;
- **damaged**: a sock's contacts pressed the item harder than its damage force (their normal
  force, MuJoCo's touch sensor on each sock);
- **sensor over**: a true F/T reading, averaged over 10 ms as :mod:`hashi_plan.verify`
  does, beyond the measuring range (the converter saturates).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hashi_plan.control.replan import Replanner
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.trace import Replan
from hashi_plan.errors import InputError
from hashi_plan.execute.stream import ServoStream
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.robot.model import Robot
from hashi_plan.sim.run import execute_stream_sim
from hashi_plan.trials.closed import closed_loop_run
from hashi_plan.trials.draws import TrialDraw, true_plan
from hashi_plan.verify.simulate import VerifyOptions, filtered

#: The paper's protocols as grasp options.
PROTOCOLS = {
    "lift": GraspOptions(lift=0.25, lift_time=2.0),
    "transport": GraspOptions(transport=True),
    "rotate": GraspOptions(transport=True, rotate=True),
}
#: How far the item may be from its planned position and count as held [m].
DROP_DISTANCE = 0.02
#: The window the true readings are averaged over before they are held against the range
#: [s]: verify's (the contact solver's single-step spikes are not loads).
SENSOR_FILTER = VerifyOptions().sensor_filter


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
        loop_ms: the controller's compute time of each period [ms] (none open-loop).
        holdable: whether any squeeze within the controller's ceiling holds the true item
            through the plan's loads (its friction without a margin, its mass:
            :func:`~hashi_plan.trials.run.holdable`); ``None`` if not asked.
        replans: the re-plans the loop asked for (``replan`` only).
    """

    draw: TrialDraw
    held: bool
    dropped_at: float | None
    dropped_phase: str | None
    damaged: bool
    sensor_over: bool
    peak_squeeze: float
    peak_reading: tuple[float, ...]
    loop_ms: tuple[float, ...] = ()
    holdable: bool | None = None
    replans: tuple[Replan, ...] = ()

    def to_record(self) -> dict:
        """The trial as JSON."""
        record = dataclasses.asdict(self)
        record["draw"]["offset"] = list(self.draw.offset)
        record["peak_reading"] = list(self.peak_reading)
        record["replans"] = [r.to_dict() for r in self.replans]
        record.pop("loop_ms")  # summarised over the trials, not listed
        return record


def run_trial(
    robot: Robot,
    plan: Plan,
    stream: ServoStream,
    draw: TrialDraw,
    sensor: SensorModel | None = None,
    *,
    controller: str = "open",
    ceiling: float | None = None,
    replanner: Replanner | None = None,
) -> TrialResult:
    """Run ``stream`` (of ``plan``) in MuJoCo on the world of ``draw``: open-loop, or with
    the squeeze controller in the loop (``"closed"``, :mod:`~hashi_plan.trials.closed`;
    ``ceiling`` the most squeeze it may command [N], by default the item's damage force),
    and with ``replanner`` re-planning (``"replan"``, which needs one)."""
    sensor = sensor or SensorModel()
    if controller == "replan" and replanner is None:
        raise InputError("the replan controller needs a replanner")
    if controller in ("closed", "replan"):
        limit = plan.item["damage_force"] if ceiling is None else ceiling
        closed = closed_loop_run(
            robot,
            plan,
            stream,
            draw,
            ceiling=limit,
            sensor=sensor,
            replanner=replanner if controller == "replan" else None,
        )
        run = closed.sim
        result = judge(plan, draw, run.times, run.item_positions, run.squeeze, run.wrenches,
                       sensor, closed.loop_ms)  # fmt: skip
        return dataclasses.replace(result, replans=closed.trace.replans)
    run = execute_stream_sim(robot, true_plan(plan, draw), stream)
    return judge(plan, draw, run.times, run.item_positions, run.squeeze, run.wrenches, sensor)


def judge(
    plan: Plan,
    draw: TrialDraw,
    times: np.ndarray,
    positions: np.ndarray,
    squeeze: np.ndarray,
    wrenches: np.ndarray,
    sensor: SensorModel,
    loop_ms: tuple[float, ...] = (),
) -> TrialResult:
    """The verdicts of one simulated trial (see the module docstring)."""
    active = times >= 0.0
    planned = np.column_stack(
        [
            np.interp(np.clip(times, plan.t[0], plan.t[-1]), plan.t, plan.object_position[:, i])
            for i in range(3)
        ]
    )
    away = (np.linalg.norm(positions - planned, axis=1) > DROP_DISTANCE) & active
    dropped_at = float(times[np.argmax(away)]) if np.any(away) else None
    phase = None
    if dropped_at is not None:
        knot = int(np.searchsorted(plan.t, dropped_at, side="right")) - 1
        phase = plan.phases[min(max(knot, 0), len(plan.phases) - 1)]
    peak = float(np.max(squeeze[active])) if np.any(active) else 0.0
    readings = [sensor.read(times[active], wrenches[active, k], draw.seed + k)[1] for k in (0, 1)]
    seen = np.max(np.abs(np.concatenate(readings)), axis=0)
    return TrialResult(
        draw=draw,
        held=dropped_at is None,
        dropped_at=dropped_at,
        dropped_phase=phase,
        damaged=peak > plan.item["damage_force"],
        sensor_over=sensor.over_range(filtered(wrenches, times, SENSOR_FILTER)[active]),
        peak_squeeze=peak,
        peak_reading=tuple(float(v) for v in seen),
        loop_ms=tuple(loop_ms),
    )
