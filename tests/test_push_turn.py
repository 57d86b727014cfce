"""The push that turns the item: the support's friction against closed forms, the socks'
forces against the item's Newton-Euler, the arc against finite differences, the re-check from
the file, and MuJoCo turning the slice where the plan has it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.errors import PlanningError
from hashi_plan.items import load_item
from hashi_plan.plan.check import Check, check_plan
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.push.friction import footprint, sliding_friction, sock_forces
from hashi_plan.primitives.push.problem import PushOptions
from hashi_plan.primitives.push.solve import plan_push
from hashi_plan.primitives.push.turn import arc_path
from hashi_plan.verify import verify_plan

TURN = np.radians(20.0)


@pytest.fixture(scope="module")
def turned(paper_robot):
    return plan_push(
        paper_robot, load_item("salmon_sashimi"), PushOptions(turn=TURN), distance=0.030
    )


def test_the_support_friction_is_the_sliding_one_translating_and_the_closed_forms_turning():
    box = dataclasses.replace(load_item("salmon_sashimi"), dimensions=(0.04, 0.04, 0.005))
    face = footprint(box, 0.3)
    force, moment = sliding_friction(face, np.array([0.02, -0.01]), 0.0, 1.0)
    assert force == pytest.approx(-np.array([2.0, -1.0]) / math.sqrt(5.0), abs=1e-12)
    assert moment == pytest.approx(0.0, abs=1e-12)
    # turning in place: no force, the moment the mean distance from the centre; a square of
    # side 2a: a (sqrt 2 + ln(1 + sqrt 2)) / 3
    force, moment = sliding_friction(face, np.zeros(2), 0.5, 1.0)
    a = 0.02
    assert np.linalg.norm(force) < 1e-12
    assert moment == pytest.approx(-a * (math.sqrt(2) + math.log(1 + math.sqrt(2))) / 3, rel=1e-3)
    # a disc of radius R: 2 R / 3
    disc = load_item("cooked_scallop")
    radius = 0.5 * disc.dimensions[0]
    force, moment = sliding_friction(footprint(disc, 0.0), np.zeros(2), -0.2, 1.0)
    assert np.linalg.norm(force) < 1e-3 and moment == pytest.approx(2 * radius / 3, rel=5e-3)


def test_the_socks_give_the_item_its_force_and_moment_pushing_within_their_cones():
    rng = np.random.default_rng(12)
    normal = np.array([np.cos(0.4), np.sin(0.4)])
    along = np.array([-normal[1], normal[0]])
    levers = np.array([-0.01 * normal - 0.02 * along, -0.01 * normal + 0.03 * along])
    for _ in range(20):
        needed = 0.05 * normal + rng.normal(scale=0.004, size=2)
        moment = rng.normal(scale=2e-4)
        lam, tau = sock_forces(levers, normal, needed, moment, 0.25)
        forces = lam[:, None] * normal + tau[:, None] * along
        assert forces.sum(axis=0) == pytest.approx(needed, abs=1e-12)
        turn = sum(r[0] * f[1] - r[1] * f[0] for r, f in zip(levers, forces, strict=True))
        assert turn == pytest.approx(moment, abs=1e-14)
        assert np.all(lam >= -1e-12) and np.all(np.abs(tau) <= 0.25 * lam + 1e-12)
    with pytest.raises(PlanningError, match="needs a sock to pull") as pull:
        sock_forces(levers, normal, np.zeros(2), 1e-3, 0.25)  # a turn on the spot
    assert pull.value.limit == "friction cone"


def test_the_arc_has_its_chord_and_turn_and_its_derivatives():
    times = np.linspace(0.0, 2.0, 2001)
    s, ds, dds = min_jerk(times / 2.0, 2.0)
    position, velocity, acceleration = arc_path(np.zeros(3), 0.3, TURN, 0.03, s, ds, dds)
    chord = position[-1] - position[0]
    assert np.linalg.norm(chord) == pytest.approx(0.03, rel=1e-12)
    assert math.atan2(chord[1], chord[0]) == pytest.approx(0.3 + TURN / 2, abs=1e-12)
    step = times[1] - times[0]
    np.testing.assert_allclose(np.gradient(position, step, axis=0)[1:-1], velocity[1:-1], atol=1e-7)
    np.testing.assert_allclose(
        np.gradient(velocity, step, axis=0)[2:-2], acceleration[2:-2], atol=1e-5
    )
    heading = np.arctan2(velocity[1:-1, 1], velocity[1:-1, 0])
    np.testing.assert_allclose(heading, 0.3 + TURN * s[1:-1], atol=1e-9)


def test_the_slice_turns_on_both_socks_as_newton_euler_has_it(turned):
    assert check_plan(turned) == []
    yaw = Rotation.from_quat(turned.object_quaternion, scalar_first=True).as_euler("xyz")[:, 2]
    assert yaw[-1] - yaw[0] == pytest.approx(TURN, abs=1e-12)
    chord = turned.object_position[-1] - turned.object_position[0]
    assert np.linalg.norm(chord) == pytest.approx(0.030, rel=1e-12)
    pushing = np.array([p == "push" for p in turned.phases])
    assert all(s.contact_active[pushing].all() for s in turned.sticks)  # both socks push
    socks = turned.sticks[0].contact_force + turned.sticks[1].contact_force
    mass = turned.item["mass"]
    weight = np.array([0.0, 0.0, -9.81 * mass])
    np.testing.assert_allclose(
        socks + turned.support_force + weight, mass * turned.object_acceleration, atol=1e-12
    )


def test_the_recheck_holds_the_turning_friction_from_the_file(turned):
    pushing = np.flatnonzero(np.array([p == "push" for p in turned.phases]))
    k = int(pushing[len(pushing) // 2])
    torque = turned.support_torque.copy()
    torque[k, 2] *= 1.2
    found = {f.check for f in check_plan(dataclasses.replace(turned, support_torque=torque))}
    assert Check.SLIDING_FRICTION_MOMENT in found and Check.MOMENT_BALANCE in found
    # the support's friction taken as a translating item's: off at every turning knot
    slide = turned.support_force.copy()
    speed = np.linalg.norm(turned.object_velocity[:, :2], axis=1)
    moving = speed > 1e-9
    slide[moving, :2] = (
        -turned.item["support_friction"]
        * turned.support_force[moving, 2:3]
        * turned.object_velocity[moving, :2]
        / speed[moving, None]
    )
    found = {f.check for f in check_plan(dataclasses.replace(turned, support_force=slide))}
    assert Check.SLIDING_FRICTION in found


def test_a_round_side_a_narrow_face_and_a_turn_on_the_spot_are_refused(paper_robot):
    with pytest.raises(PlanningError, match="round where the socks would touch it") as round_:
        plan_push(paper_robot, load_item("cooked_scallop"), PushOptions(turn=TURN), distance=0.03)
    assert round_.value.limit == "push turn"
    salmon = load_item("salmon_sashimi")
    with pytest.raises(PlanningError, match="do not fit on it"):
        plan_push(paper_robot, salmon, PushOptions(turn=TURN, spread=0.05), distance=0.03)
    with pytest.raises(PlanningError, match="needs a sock to pull"):  # 60 deg over 3 mm
        plan_push(paper_robot, salmon, PushOptions(turn=np.radians(60.0)), distance=0.003)


@pytest.mark.slow
def test_mujoco_turns_the_slice_where_the_plan_has_it(turned, paper_robot):
    verdict = verify_plan(paper_robot, turned)
    assert verdict.passed, verdict.reasons
    run = verdict.run
    moved = run.item_positions[-1] - run.item_positions[0]
    planned = turned.object_position[-1] - turned.object_position[0]
    assert np.linalg.norm(moved - planned) < 1e-3
    start = Rotation.from_quat(run.item_quaternions[0], scalar_first=True)
    end = Rotation.from_quat(run.item_quaternions[-1], scalar_first=True)
    assert (end * start.inv()).as_euler("xyz")[2] == pytest.approx(TURN, abs=np.radians(1.0))
