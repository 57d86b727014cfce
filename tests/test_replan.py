"""Re-planning the rest of the motion from the loop's estimates: the estimates against the
simulated item's truth, the re-plan's squeeze against the static law, the loop following the
new plan's goals, a refusal leaving everything as it was, and the solve on a thread."""

from __future__ import annotations

import dataclasses
import json
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.control.knots import lift_squeeze
from hashi_plan.control.loop import squeeze_ceiling
from hashi_plan.control.replan import (
    FRICTION_MOVED,
    LATENCY,
    MASS_MOVED,
    MOST_REPLANS,
    InlineExecutor,
    Replanner,
    warm_up,
)
from hashi_plan.control.replan_process import ReplanProcess
from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.trace import FIELDS, ControlTrace, Replan
from hashi_plan.execute.stream import build_stream
from hashi_plan.items import load_item
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.interrupt import REQUESTED
from hashi_plan.trials import PROTOCOLS, TrialDraw
from hashi_plan.trials.closed import closed_loop_run


@pytest.fixture(scope="module")
def lift(paper_robot):
    planner = Planner(paper_robot)
    item, options = load_item("sushi_roll"), PROTOCOLS["lift"]
    plan = planner.grasp(item, options)
    stream = build_stream(paper_robot, plan)
    return planner, item, options, plan, stream, squeeze_ceiling(paper_robot, item, options)


def test_the_belief_moves_past_its_thresholds_only(paper_robot, lift):
    planner, item, options, plan, _, _ = lift
    replanner = Replanner(planner, item, options, plan)
    m, mu = item.mass, item.friction
    assert replanner.wanted(None, None) is None
    assert replanner.wanted(m * (1.0 + 0.9 * MASS_MOVED), mu * (FRICTION_MOVED + 0.01)) is None
    heavier, lighter = m * (1.0 + 1.1 * MASS_MOVED), m * (1.0 - 1.1 * MASS_MOVED)
    assert replanner.wanted(heavier, None) == (heavier, mu)
    assert replanner.wanted(lighter, None) is None  # lighter: its plan's squeeze stays
    assert replanner.wanted(m, 0.5 * mu) == (m, 0.5 * mu)
    replanner.records.extend([Replan(0.0, None, m, mu, 2.0, None, 0.0, "x")] * MOST_REPLANS)
    assert replanner.wanted(m, 0.5 * mu) is None  # the run has had its re-plans


def test_the_inline_executor_carries_a_jobs_error_as_a_pool_would():
    def fail():
        raise KeyError("job")

    future = InlineExecutor().submit(fail)
    assert future.done() and isinstance(future.exception(), KeyError)
    assert InlineExecutor().submit(lambda x: 2 * x, 21).result() == 42


def test_a_logged_replan_without_its_fields_is_refused_in_one_line():
    empty = {name: [] for name in FIELDS}
    assert ControlTrace.from_dict(empty).replans == ()  # a log from before re-planning
    with pytest.raises(ValueError, match="replans: a record needs exactly the keys"):
        ControlTrace.from_dict({**empty, "replans": [{"requested": 1.0}]})


def _run(paper_robot, lift, draw, replanner=None):
    _, _, _, plan, stream, ceiling = lift
    return closed_loop_run(paper_robot, plan, stream, draw, ceiling=ceiling,
                           sensor=SensorModel(), replanner=replanner)  # fmt: skip


@pytest.mark.slow
def test_a_lighter_item_keeps_its_plan(paper_robot, lift):
    """20 % lighter than the belief: no re-plan (its friction is still the guess), and the
    run is the one without a replanner, goal for goal."""
    planner, item, options, plan, _, _ = lift
    replanner = Replanner(planner, item, options, plan)
    run = _run(paper_robot, lift, TrialDraw(mass=0.8), replanner)
    assert run.trace.replans == () and replanner.plan is plan
    alone = _run(paper_robot, lift, TrialDraw(mass=0.8))
    np.testing.assert_array_equal(run.commanded, alone.commanded)


@pytest.mark.slow
@pytest.mark.parametrize("mass", [1.2, 1.25])
def test_a_heavier_item_is_replanned_at_its_measured_mass(paper_robot, lift, mass):
    """The sushi roll is 20 or 25 % heavier than the belief. The loop measures the mass it
    carries within 3 % of the simulated item's, and re-plans with it. The new plan's
    squeeze at the lift is the belief's scaled by the mass, as the static law has it where
    friction binds (n = m g s / (2 mu)). From the moment it is followed, every goal is the
    new plan's stream's tip pressed along the new plan's normal (FK of the ticks, within a
    horn tick's motion at the tip, 0.25 mm)."""
    planner, item, options, plan, _, _ = lift
    replanner = Replanner(planner, item, options, plan)
    run = _run(paper_robot, lift, TrialDraw(mass=mass), replanner)
    followed = [r for r in run.trace.replans if r.applied is not None]
    assert len(followed) == 1
    replan = followed[0]
    # a re-plan asked for earlier, within the lift's loads, may have come too near the range
    refused = [r for r in run.trace.replans if r.applied is None]
    assert all("of a sensor's range" in r.reason for r in refused)
    logged = ControlTrace.from_dict(json.loads(json.dumps(run.trace.to_dict())))
    assert logged.replans == run.trace.replans  # the run log keeps it as it was
    truth = mass * item.mass
    assert replan.applied == pytest.approx(replan.requested + LATENCY, abs=0.011)
    assert replan.mass == pytest.approx(truth, rel=0.03) and replan.friction == item.friction
    new = replanner.plan
    assert new.item["mass"] == replan.mass and replan.squeeze == lift_squeeze(new)
    assert lift_squeeze(new) / lift_squeeze(plan) == pytest.approx(
        replan.mass / item.mass, rel=0.01
    )
    stream = build_stream(paper_robot, new)
    first = int(np.searchsorted(stream.t, replan.applied - 1e-9))
    start = int(np.searchsorted(run.trace.t, replan.applied - 1e-9))
    worst = 0.0
    for row, k in zip(range(start, len(run.trace.t)), range(first, len(stream.t)), strict=False):
        knot = min(int(np.searchsorted(new.t, stream.t[k], side="right")) - 1, len(new.t) - 1)
        base = Rotation.from_quat(new.base_quaternion[knot], scalar_first=True).as_matrix()
        for stick in (0, 1):
            kinematics, cols = paper_robot.sticks[stick], slice(3 * stick, 3 * stick + 3)
            tips = [
                paper_robot.tip_in_gripper(
                    stick, kinematics.fk(paper_robot.ticks_to_joints(stick, ticks[k, cols]))
                )
                for ticks in (run.commanded, stream.goal)
            ]
            normal = base.T @ new.sticks[stick].contact_normal[knot]
            worst = max(
                worst, float(np.linalg.norm(tips[0] - tips[1] - run.trace.press[row] * normal))
            )
    assert worst < 0.25e-3


@pytest.mark.slow
def test_a_slip_measures_the_friction_and_a_refused_replan_changes_nothing(paper_robot, lift):
    """Friction at 0.35 of the belief: the grasp slips at the lift-off. The friction its use
    measured on the cones' edge is the simulated item's within 10 %; planned with it (margin
    1.3) the grasp needs more squeeze than the sensors' range allows, so the re-plan is
    refused, saying so, and the run is the one without a replanner, goal for goal."""
    planner, item, options, plan, _, _ = lift
    draw = TrialDraw(friction=0.35)
    replanner = Replanner(planner, item, options, plan)
    run = _run(paper_robot, lift, draw, replanner)
    alone = _run(paper_robot, lift, draw)
    assert len(run.trace.replans) == 1
    replan = run.trace.replans[0]
    assert replan.friction == pytest.approx(0.35 * item.friction, rel=0.10)
    assert replan.margin == 1.3 and replan.applied is None and replan.squeeze is None
    assert "squeeze" in replan.reason and "sensor" in replan.reason
    assert replanner.plan is plan
    np.testing.assert_array_equal(run.commanded, alone.commanded)


@pytest.mark.slow
def test_a_replan_on_a_thread_is_followed_once_done_and_its_latency_passed(paper_robot, lift):
    """On a thread (as on hardware) the loop's poll returns nothing before the latency,
    whatever the solve's state, and the new plan once the solve is done after it."""
    planner, item, options, plan, _, _ = lift
    with ThreadPoolExecutor(1) as executor:
        replanner = Replanner(planner, item, options, plan, executor=executor)
        replanner.request(1.0, 1.2 * item.mass, item.friction)
        assert replanner.poll(1.0 + 0.99 * LATENCY) is None
        deadline = time.monotonic() + 120.0  # a bound on the wait, not a timing check
        adopted = None
        while not replanner.records and time.monotonic() < deadline:
            adopted = replanner.poll(1.0 + LATENCY)
            time.sleep(0.01)
    assert adopted is not None and adopted.plan.item["mass"] == pytest.approx(1.2 * item.mass)
    assert replanner.records[-1].applied == 1.0 + LATENCY
    assert len(adopted.stream.t) == len(build_stream(paper_robot, plan).t)


@pytest.mark.slow
def test_a_replan_in_flight_stops_when_the_run_ends(paper_robot, lift):
    """The run ends while a re-plan solves on its thread: ``cancel`` stops the solver at its
    next iteration and waits; nothing is recorded, and the stop does not outlive it (the
    next solve, on the same planner, solves)."""
    planner, item, options, plan, _, _ = lift
    with ThreadPoolExecutor(1) as executor:
        replanner = Replanner(planner, item, options, plan, executor=executor)
        replanner.request(1.0, 1.2 * item.mass, item.friction)
        future = replanner.in_flight
        replanner.cancel()
        assert future.done() and replanner.records == [] and replanner.in_flight is None
        stopped = future.exception()
        # stopped mid-solve, or it had finished first: never a failed solve in its place
        assert stopped is None or isinstance(stopped, KeyboardInterrupt)
    assert planner.grasp(item, options, warm_start=plan).t.shape == plan.t.shape


def test_a_measured_friction_keeps_its_margin_for_the_next_replan(paper_robot, lift):
    """Once a re-plan has planned with a measured friction (margin 1.3), a later one for the
    mass alone keeps that margin: the friction is still the measured one."""
    planner, item, options, plan, _, _ = lift
    replanner = Replanner(planner, item, options, plan)
    replanner.request(1.0, item.mass, 0.7 * item.friction)
    assert replanner.poll(1.0 + LATENCY) is not None
    replanner.request(2.0, 1.2 * item.mass, replanner.friction)
    assert replanner.poll(2.0 + LATENCY) is not None
    assert [r.margin for r in replanner.records] == [1.3, 1.3]


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["transport", "rotate"])
def test_a_replan_leaves_the_loop_its_headroom_on_the_sensors(paper_robot, protocol):
    """A sushi roll 20 % heavier, re-planned 2 s in: a re-plan is followed only if its
    readings from then on stay within 90 % of the sensors' range (or no nearer than the plan
    in force's). In the transport they do; in the rotation trials the heavier grasp reads
    past 90 % (the solve itself says so), and the re-plan is refused, naming the range."""
    planner, item, options = Planner(paper_robot), load_item("sushi_roll"), PROTOCOLS[protocol]
    plan = planner.grasp(item, options)
    ranges = SensorModel().ranges
    ahead = plan.t >= 2.0

    def nearest(p):
        return np.max(np.abs(np.stack([s.sensor_wrench[ahead] for s in p.sticks], 1)) / ranges)

    replanner = Replanner(planner, item, options, plan)
    replanner.request(2.0, 1.2 * item.mass, item.friction)
    adopted = replanner.poll(2.0 + LATENCY)
    heavier = planner.grasp(dataclasses.replace(item, mass=1.2 * item.mass), options)
    if nearest(heavier) <= max(0.9, nearest(plan)):
        assert adopted is not None and nearest(adopted.plan) <= max(0.9, nearest(plan))
        assert protocol == "transport"  # as measured; a change here is worth a look
    else:
        assert adopted is None and "of a sensor's range" in replanner.records[-1].reason
        assert protocol == "rotate"


@pytest.mark.slow
def test_a_replan_in_a_process_of_its_own_is_the_inline_one_and_stops_when_asked(paper_robot, lift):
    """As on hardware: the worker's planner (rebuilt from the profile) re-plans to the
    inline re-plan's squeeze, to round-off; and a re-plan in flight stops when the run ends,
    the worker solving the next one."""
    planner, item, options, plan, _, _ = lift
    inline = Replanner(planner, item, options, plan)
    inline.request(1.0, 1.2 * item.mass, item.friction)
    expected = inline.poll(1.0 + LATENCY)
    with ReplanProcess(planner) as executor:
        replanner = Replanner(planner, item, options, plan, executor=executor)
        replanner.prepare()
        replanner.request(1.0, 1.2 * item.mass, item.friction)
        replanner.in_flight.result(timeout=120.0)  # a bound on the wait, not a timing check
        adopted = replanner.poll(1.0 + LATENCY)
        assert adopted is not None
        np.testing.assert_allclose(adopted.tables.squeeze, expected.tables.squeeze, atol=1e-9)
        np.testing.assert_array_equal(adopted.stream.goal, expected.stream.goal)
        replanner.request(2.0, 1.4 * item.mass, item.friction)
        future = replanner.in_flight
        replanner.cancel()
        assert future.done() and replanner.in_flight is None and len(replanner.records) == 1
        stopped = future.exception()
        assert stopped is None or isinstance(stopped, KeyboardInterrupt)
        again = executor.submit(warm_up, planner, item, options, plan)
        assert again.result(timeout=120.0) is None  # the stop did not outlive the solve
        # the relay, proven: while the flag is set the worker's solvers see the stop, and a
        # solve then ends at its first iteration; cleared, they solve again
        executor.stop_flag.set()
        deadline = time.monotonic() + 60.0
        while not executor.submit(_stop_seen, planner).result() and time.monotonic() < deadline:
            time.sleep(0.01)
        stopped = executor.submit(warm_up, planner, item, options, plan).exception(timeout=120.0)
        assert isinstance(stopped, KeyboardInterrupt)
        executor.stop_flag.clear()
        while executor.submit(_stop_seen, planner).result() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert executor.submit(warm_up, planner, item, options, plan).result(timeout=120.0) is None


def _stop_seen(planner) -> bool:
    """In a worker: whether its solvers would stop now."""
    return REQUESTED.is_set()
