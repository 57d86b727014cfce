"""The closed loop on the Dynamixel backend: the real dynamixel_sdk against the emulator, the
F/T readings replayed from a simulated run in which the grasp slips, and a sensor that
stops answering; and the loop's trace through the log."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import EMULATOR_LATENCY, EMULATOR_START_TIMEOUT
from scipy.spatial.transform import Rotation

from hashi_plan.control import RecordedSource, SqueezeLoop
from hashi_plan.control.knots import lift_squeeze
from hashi_plan.control.loop import contact_stiffness
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.squeeze import HEADROOM, SHORTFALL
from hashi_plan.control.trace import FIELDS, ControlTrace
from hashi_plan.errors import ServoLimitError
from hashi_plan.execute import XC330Emulator, build_stream
from hashi_plan.execute.dynamixel import DynamixelOptions, execute_stream
from hashi_plan.execute.homing import HomingOptions
from hashi_plan.items import load_item
from hashi_plan.primitives.grasp.budget import squeeze_budget
from hashi_plan.primitives.grasp.problem import GraspOptions, build_scene
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.sim.run import execute_stream_sim
from hashi_plan.trials.draws import TrialDraw, true_plan

FAST = DynamixelOptions(
    baud=1_000_000,
    homing=HomingOptions(method="none"),
    latency=EMULATOR_LATENCY,
    start_timeout=EMULATOR_START_TIMEOUT,
    real_time=False,
)


@pytest.fixture(scope="module")
def grasp(paper_robot):
    """The grape's grasp, its stream, its squeeze ceiling, and the 1 kHz readings of a
    simulated run of it on a grape of 0.45 of the belief's friction (it slips)."""
    item, options = load_item("grape"), GraspOptions()
    plan = plan_grasp(paper_robot, item, options)
    stream = build_stream(paper_robot, plan)
    ceiling = squeeze_budget(paper_robot, build_scene(paper_robot, item, options), options)
    run = execute_stream_sim(paper_robot, true_plan(plan, TrialDraw(friction=0.45)), stream)
    sampled = [SensorModel().read(run.times, run.wrenches[:, k], seed=5 + k) for k in (0, 1)]
    readings = np.stack([sampled[0][1], sampled[1][1]], axis=1)
    return plan, stream, ceiling.binding[1], sampled[0][0], readings


@pytest.fixture
def layout(paper_robot):
    return {s.id: s.model for s in paper_robot.servos.servos}


def _run(paper_robot, grasp, layout, source, options=FAST):
    plan, stream, ceiling, _, _ = grasp
    loop = SqueezeLoop(paper_robot, plan, source, ceiling=ceiling)
    period = 1.0 / stream.rate
    with XC330Emulator(layout, homed=True, clock="virtual", step=0.5 * period) as emulator:
        report = execute_stream(paper_robot, stream, emulator.port, options, loop=loop)
        written = [emulator.servos[i].get("goal_position") for i in stream.ids]
        emulator.tick(1.0)  # a second more: the servos settle on what they were told last
        held = {
            name: [emulator.servos[i].get(name) for i in stream.ids]
            for name in ("goal_position", "present_position", "torque_enable")
        }
    return report, written, held


def test_replayed_slip_presses_the_tips_along_their_normals(paper_robot, grasp, layout):
    """The replay reads the grasp slipping (the grape carried less than it was), so the loop
    raises the squeeze to its bound. Every goal it wrote is the stream's tip moved the
    loop's press along its contact normal, as the FK of its ticks shows, within a horn
    tick's motion at the tip (0.25 mm); and the press never passes its bound."""
    plan, stream, ceiling, times, readings = grasp
    report, _, _ = _run(paper_robot, grasp, layout, RecordedSource(times, readings))
    assert report.completed, report.fault
    trace = report.control
    lift = plan.t[plan.phases.index("lift")]
    assert trace.t[0] == pytest.approx(lift, abs=0.5 / stream.rate)
    np.testing.assert_allclose(np.diff(trace.t), 1.0 / stream.rate)
    # the press's bounds: the most less half the plan's squeeze, and the room the readings
    # leave beyond the present one over the knots ahead
    stiffness = contact_stiffness(plan)
    cap = (HEADROOM * ceiling - SHORTFALL * lift_squeeze(plan)) / stiffness
    before = np.r_[0.0, trace.press[:-1]]
    bound = np.clip(np.minimum(cap, before + trace.allowance / stiffness), 0.0, None)
    assert np.all(trace.press <= bound + 1e-15) and np.all(trace.target <= HEADROOM * ceiling)
    assert np.any(np.isclose(trace.press, bound, rtol=1e-12))  # raised all the way
    # each controlled sample k's goal is the stream's goal k pressed
    first = int(np.searchsorted(stream.t, trace.t[0] - 1e-9))
    worst = 0.0
    for row, k in enumerate(range(first, first + len(trace.t))):
        press = trace.press[row]
        knot = min(int(np.searchsorted(plan.t, stream.t[k], side="right")) - 1, len(plan.t) - 1)
        for stick in (0, 1):
            kinematics = paper_robot.sticks[stick]
            planned = paper_robot.ticks_to_joints(stick, stream.goal[k, 3 * stick : 3 * stick + 3])
            commanded = paper_robot.ticks_to_joints(
                stick, report.commanded[k, 3 * stick : 3 * stick + 3]
            )
            moved = paper_robot.tip_in_gripper(stick, kinematics.fk(commanded)) - (
                paper_robot.tip_in_gripper(stick, kinematics.fk(planned))
            )
            normal = _normal_in_gripper(plan, knot, stick)
            worst = max(worst, float(np.linalg.norm(moved - press * normal)))
    assert worst < 0.25e-3
    assert trace.press[-1] > 2 * 0.25e-3  # the press is several ticks, not rounding


def _normal_in_gripper(plan, knot, stick):
    base = Rotation.from_quat(plan.base_quaternion[knot], scalar_first=True).as_matrix()
    return base.T @ plan.sticks[stick].contact_normal[knot]


@pytest.mark.parametrize("on_fault", ["hold", "release"])
def test_a_sensor_that_stops_answering_stops_the_motion(paper_robot, grasp, layout, on_fault):
    """The recording ends 0.3 s after the lift: at the first sample more than the source's
    timeout after its last reading the run stops, writes nothing more, and the servos hold
    the last goal (or are released), as for a servo fault."""
    plan, stream, _, times, readings = grasp
    lift = plan.t[plan.phases.index("lift")]
    kept = times < lift + 0.3  # (a timeout off the sample grids: no tie to round)
    source = RecordedSource(times[kept], readings[kept], timeout=0.0155)
    options = DynamixelOptions(**{**FAST.__dict__, "on_fault": on_fault})
    report, written, held = _run(paper_robot, grasp, layout, source, options)
    silent = int(np.argmax(stream.t > times[kept][-1] + 0.0155))
    assert not report.completed and report.fault_phase == "streaming"
    assert report.fault.startswith("F/T sensors: the F/T sensors gave no sample")
    assert report.fault_sample == silent and report.sent == silent
    assert held["goal_position"] == written  # nothing written after the fault
    if on_fault == "hold":
        assert held["torque_enable"] == [1] * 6
        np.testing.assert_array_equal(held["present_position"], written)
    else:
        assert held["torque_enable"] == [0] * 6


def _trace(periods: int) -> ControlTrace:
    rng = np.random.default_rng(2)
    use = rng.uniform(0.0, 1.0, (periods, 2))
    use[1:2, 0] = np.inf  # no positive normal force that period
    return ControlTrace(
        t=np.arange(periods) * 0.01, normal_force=rng.uniform(0, 1, (periods, 2)),
        friction_use=use, deficit=rng.uniform(0, 1, periods), target=rng.uniform(0, 1, periods),
        press=rng.uniform(0, 1e-3, periods), allowance=rng.uniform(0, 1, periods),
        loop_ms=rng.uniform(0, 5, periods), wrench=rng.normal(0, 0.1, (periods, 2, 6)),
    )  # fmt: skip


def test_a_trace_survives_the_log_and_a_damaged_one_is_refused():
    """The log's control block as JSON and back: every field equal, a use of inf (no
    positive normal force) kept; a block whose fields disagree in length, or a row of the
    wrong shape, is refused naming it."""
    trace = _trace(5)
    again = ControlTrace.from_dict(json.loads(json.dumps(trace.to_dict(), allow_nan=False)))
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(again, name), getattr(trace, name))
    doc = trace.to_dict()
    doc["press"] = doc["press"][:-1]
    with pytest.raises(ValueError, match="unequal row counts"):
        ControlTrace.from_dict(doc)
    doc = trace.to_dict()
    doc["wrench"] = [row[0] for row in doc["wrench"]]
    with pytest.raises(ValueError, match="control wrench has rows of shape"):
        ControlTrace.from_dict(doc)


class _RefusingLoop:
    """A loop whose estimate refuses the read-back from the given sample on (as the stick
    model does for joints beyond a limit)."""

    def __init__(self, robot, plan, stream, sample: int) -> None:
        self.stream, self.sample = stream, sample

    def command(self, now, goal, measured):
        if now >= self.stream.t[self.sample] - 1e-9:
            raise ServoLimitError("pitch", 0.5, -0.35, 0.35, "rad")
        return goal

    def trace(self) -> ControlTrace:
        return _trace(0)


def test_read_back_the_loop_cannot_estimate_from_stops_the_stream(paper_robot, grasp, layout):
    plan, stream, _, _, _ = grasp
    loop = _RefusingLoop(paper_robot, plan, stream, sample=130)
    period = 1.0 / stream.rate
    with XC330Emulator(layout, homed=True, clock="virtual", step=0.5 * period) as emulator:
        report = execute_stream(paper_robot, stream, emulator.port, FAST, loop=loop)
        torque = [emulator.servos[i].get("torque_enable") for i in stream.ids]
    assert not report.completed and report.fault_sample == 130 and report.sent == 130
    assert report.fault.startswith("closed loop: pitch")
    assert torque == [1] * 6  # held, as on_fault says
