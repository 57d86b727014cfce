"""The squeeze controller: its law on synthetic readings, its bounds, and in the loop in
MuJoCo against the open loop on the same draw."""

from __future__ import annotations

import numpy as np
import pytest

from hashi_plan.control.sensor import SensorModel
from hashi_plan.control.squeeze import (
    HEADROOM,
    LOWER,
    MASS_WINDOW,
    RAISE,
    SHORTFALL,
    SqueezeController,
    press_step,
)
from hashi_plan.execute.stream import build_stream
from hashi_plan.items import load_item
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.stick_model import tree_coordinates, wrench_function
from hashi_plan.primitives.grasp.budget import squeeze_budget
from hashi_plan.primitives.grasp.problem import build_scene
from hashi_plan.trials import PROTOCOLS, TrialDraw, run_trial
from hashi_plan.trials.closed import closed_loop_run

JOINTS = np.array([[0.02, 0.05, -0.15], [0.02, -0.05, 0.15]])
NORMALS = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
GRAVITY = np.array([0.0, 0.0, 9.81])  # gripper frame: z down
MASS = 0.02


def _readings(robot, squeeze: float, carried: float) -> np.ndarray:
    """What the two sensors read (the stick model's wrench) when each contact presses with
    ``squeeze`` and the two carry ``carried`` of the item's weight between them."""
    lift = -0.5 * carried * MASS * GRAVITY  # each stick's share, opposing gravity
    out = []
    for stick in (0, 1):
        force = squeeze * NORMALS[stick] + lift
        x = tree_coordinates(robot, stick, JOINTS[stick])
        out.append(np.asarray(wrench_function(robot, stick)(x, force, NORMALS[stick], GRAVITY)))
    return np.array(out).reshape(2, 6)


def _controller(robot, ceiling: float = 2.0, lifted: bool = True) -> SqueezeController:
    """A controller for a 0.3 N grasp; ``lifted``: past its lift-off already (the steady
    law), else at it."""
    controller = SqueezeController(robot, squeeze=0.3, ceiling=ceiling, stiffness=2000.0,
                                   mu=0.5, mass=MASS)  # fmt: skip
    controller.lifting = lifted
    return controller


def test_the_lift_off_starts_at_the_most_and_a_carried_relaxed_grasp_lowers_it(paper_robot):
    controller = _controller(paper_robot, lifted=False)
    controller.update(JOINTS, _readings(paper_robot, 0.3, 1.0), NORMALS, GRAVITY)
    assert controller.lifting and controller.target == pytest.approx(HEADROOM * 2.0)
    for _ in range(3):  # squeezed harder, the friction use is low: relaxed
        controller.update(JOINTS, _readings(paper_robot, 1.0, 1.0), NORMALS, GRAVITY)
    assert controller.target == pytest.approx(HEADROOM * 2.0 * LOWER**3)


def test_the_press_stops_where_the_readings_reach_their_headroom(paper_robot):
    """The allowance is the squeeze the readings leave room for beyond the present: the
    press grows by at most that (in depth, over the contact's stiffness), and gives back
    what it is past it."""
    controller = _controller(paper_robot)
    controller.target = 1.5
    controller.update(JOINTS, _readings(paper_robot, 0.3, 1.0), NORMALS, GRAVITY, allowance=0.1)
    assert controller.press == pytest.approx(0.1 / 2000.0)
    controller.update(JOINTS, _readings(paper_robot, 0.4, 1.0), NORMALS, GRAVITY, allowance=-0.04)
    assert controller.press == pytest.approx(0.06 / 2000.0)


def test_a_slipping_grasp_raises_the_target_to_its_ceiling_and_no_further(paper_robot):
    controller = _controller(paper_robot)
    controller.update(JOINTS, _readings(paper_robot, 0.3, 1.0), NORMALS, GRAVITY)  # carried
    assert controller.target == pytest.approx(0.3)
    targets = []
    for _ in range(30):  # then half as much carried: slipping
        controller.update(JOINTS, _readings(paper_robot, 0.3, 0.5), NORMALS, GRAVITY)
        targets.append(controller.target)
    steps = np.diff(np.r_[0.3, targets])
    rises = steps > 0.0
    # every change a rise by RAISE, but the last, which stops at the ceiling's share
    ratios = np.r_[0.3, targets][1:][rises] / np.r_[0.3, targets][:-1][rises]
    np.testing.assert_allclose(ratios[:-1], RAISE, rtol=1e-12)
    assert np.all(steps >= 0.0) and targets[-1] == pytest.approx(HEADROOM * 2.0)
    assert max(targets) <= HEADROOM * 2.0
    assert controller.press <= (HEADROOM * 2.0 - SHORTFALL * 0.3) / 2000.0 + 1e-15


def test_one_noisy_period_is_not_a_slip(paper_robot):
    """The carried load is smoothed: one period reading half the weight (a count's noise on a
    light item) does not raise the target; the same for three periods in a row does."""
    controller = _controller(paper_robot)
    for _ in range(5):
        controller.update(JOINTS, _readings(paper_robot, 0.3, 1.0), NORMALS, GRAVITY)
    controller.update(JOINTS, _readings(paper_robot, 0.3, 0.5), NORMALS, GRAVITY)
    assert controller.target == pytest.approx(0.3)
    for _ in range(2):
        controller.update(JOINTS, _readings(paper_robot, 0.3, 0.5), NORMALS, GRAVITY)
    assert controller.target > 0.3


def test_an_item_left_on_the_support_is_a_slip(paper_robot):
    """Never carried (the sticks slide up past it at the lift-off): against its own record it
    is not slipping, against the mass the plan carries it is."""
    quiet, lifting = _controller(paper_robot), _controller(paper_robot)
    for _ in range(3):
        quiet.update(JOINTS, _readings(paper_robot, 0.3, 0.0), NORMALS, GRAVITY)
        lifting.update(JOINTS, _readings(paper_robot, 0.3, 0.0), NORMALS, GRAVITY, MASS)
    assert quiet.target == pytest.approx(0.3)
    assert lifting.target == pytest.approx(0.3 * RAISE**3)


def test_an_item_lighter_than_the_belief_is_not_a_slip(paper_robot):
    """Carried at 0.8 of the belief's weight from the start (a lighter item), and steady:
    the target stays."""
    controller = _controller(paper_robot)
    for _ in range(10):
        controller.update(JOINTS, _readings(paper_robot, 0.3, 0.8), NORMALS, GRAVITY)
    assert controller.target == pytest.approx(0.3)


def test_a_carried_relaxed_grasp_lowers_the_target_back_to_the_plans(paper_robot):
    controller = _controller(paper_robot)
    controller.target = 0.6
    for _ in range(100):  # fully carried, friction use low: room to spare
        controller.update(JOINTS, _readings(paper_robot, 0.6, 1.0), NORMALS, GRAVITY)
    assert controller.target == pytest.approx(0.3)  # the floor: the plan's squeeze
    controller.target = 0.6
    controller.update(JOINTS, _readings(paper_robot, 0.6, 1.0), NORMALS, GRAVITY)
    assert controller.target == pytest.approx(0.6 * LOWER)


def test_a_sensor_near_its_range_stops_the_rise(paper_robot):
    controller = _controller(paper_robot, ceiling=100.0)
    readings = _readings(paper_robot, 0.3, 0.5)
    readings[0, 3] = 0.95 * SensorModel().torque_range  # a torque near the range, slipping
    controller.update(JOINTS, readings, NORMALS, GRAVITY)
    assert controller.target == pytest.approx(0.3)  # not raised (and not below the plan's)


@pytest.mark.parametrize("delay", [1, 2, 3])
@pytest.mark.parametrize("ratio", [0.5, 0.75, 1.0, 1.25, 1.5])
def test_the_press_settles_on_a_contact_stiffer_or_softer_than_the_belief(delay, ratio):
    r"""The press against a contact whose stiffness is ``ratio`` times the belief's, seen
    ``delay`` periods late (the servos and the sensors' window: two in MuJoCo): the squeeze
    :math:`f_k = f_0 + \rho k \delta_{k-D}` settles on the target, the error shrinking
    every 40 periods by a factor of ten at least, and never rings up."""
    stiffness, target, plan = 2000.0, 0.6, 0.3
    presses = [0.0] * (delay + 1)
    errors = []
    for _ in range(200):
        squeeze = plan + ratio * stiffness * presses[-1 - delay]
        errors.append(abs(target - squeeze))
        presses.append(press_step(presses[-1], target - squeeze, stiffness, np.inf))
    errors = np.array(errors)
    assert errors[-1] < 1e-6 * errors[0]
    for start in range(40, 200, 40):  # the envelope over each 40 periods falls tenfold
        floor = 1e-12  # the rounding of the sums
        assert errors[start : start + 40].max() <= max(
            0.1 * errors[start - 40 : start].max(), floor
        )


@pytest.fixture(scope="module")
def lift(paper_robot):
    planner = Planner(paper_robot)
    item, options = load_item("sushi_roll"), PROTOCOLS["lift"]
    plan = planner.grasp(item, options)
    ceiling = squeeze_budget(paper_robot, build_scene(paper_robot, item, options), options)
    return plan, build_stream(paper_robot, plan, 100.0), ceiling.binding[1]


@pytest.mark.slow
def test_the_closed_loop_holds_the_sushi_roll_the_open_loop_drops(paper_robot, lift):
    """Friction at 0.45 of the belief: the plan's squeeze (friction over a margin of two)
    is too little; the controller finds the grip within the sensors' range."""
    plan, stream, ceiling = lift
    draw = TrialDraw(friction=0.45)
    opened = run_trial(paper_robot, plan, stream, draw)
    closed = run_trial(paper_robot, plan, stream, draw, controller="closed", ceiling=ceiling)
    assert not opened.held and closed.held
    assert closed.peak_squeeze <= ceiling and not closed.sensor_over and not closed.damaged
    assert len(closed.loop_ms) > 100 and all(np.isfinite(closed.loop_ms))


@pytest.mark.slow
def test_the_controller_never_presses_past_its_ceiling(paper_robot, lift):
    """Friction at 0.3 of the belief: nothing within the range holds it; the press stops at
    the ceiling, and no contact force passes it."""
    plan, stream, ceiling = lift
    run = closed_loop_run(
        paper_robot, plan, stream, TrialDraw(friction=0.3), ceiling=ceiling, sensor=SensorModel()
    )
    item = plan.item
    stiffness = 1.0 / (1.0 / item["contact_stiffness"] + 1.0 / plan.geometry["tip_stiffness"])
    lifted = plan.phases.index("lift")
    squeeze = np.mean([s.contact_force[lifted] @ s.contact_normal[lifted] for s in plan.sticks])
    assert run.press.max() <= (HEADROOM * ceiling - SHORTFALL * squeeze) / stiffness + 1e-15
    assert run.press.max() > 0.0  # it did press
    assert run.sim.squeeze.max() <= ceiling
    # until the lift the loop passes the stream through; then it presses
    lift = int(np.searchsorted(stream.t, plan.t[lifted] - 1e-9))
    assert run.commanded.shape == stream.goal.shape
    np.testing.assert_array_equal(run.commanded[:lift], stream.goal[:lift])
    assert np.any(run.commanded[lift:] != stream.goal[lift:])


@pytest.mark.parametrize(("carried", "moved"), [(1.02, False), (1.2, True)])
def test_a_carried_mass_off_the_belief_by_more_than_its_noise_is_measured(
    paper_robot, carried, moved
):
    """Carried at 1.02 or 1.2 times the belief's 20 g, steadily, past the lift-off: the mean
    over the window is the carried mass (the readings are the stick model's own), given for
    a re-plan only where it is off the belief's by more than four times the mean's noise
    (0.73 g: 0.4 g is within it, 4 g is not)."""
    controller = _controller(paper_robot, ceiling=100.0)
    readings = _readings(paper_robot, 0.3, carried)
    for _ in range(MASS_WINDOW - 1):
        controller.update(JOINTS, readings, NORMALS, GRAVITY, planned=carried * MASS)
        assert controller.carried_mass() is None  # the window not yet full
    controller.update(JOINTS, readings, NORMALS, GRAVITY, planned=carried * MASS)
    if moved:
        assert controller.carried_mass() == pytest.approx(carried * MASS, rel=1e-6)
    else:
        assert controller.carried_mass() is None
