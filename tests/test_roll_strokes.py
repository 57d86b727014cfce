"""Turns beyond one stroke: the reachable angle, several strokes with put-downs and regrasps."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import load_item
from hashi_plan.plan.check import check_plan
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.primitives.roll.problem import RollOptions, build_roll
from hashi_plan.primitives.roll.solve import plan_roll
from hashi_plan.primitives.roll.stroke import solve_roll_problem
from hashi_plan.verify import verify_plan


@pytest.mark.slow
def test_a_kept_roll_problem_solves_as_one_built_for_its_stroke(paper_robot):
    """A planner keeps one built problem per structure and solves every stroke of it with
    new parameters. Set up and solved for the grape's 50 degrees, then for another item of
    the same structure (the edamame, an ellipsoid) and for the grape's 30 degrees, the
    kept problem finds what a problem built afresh for each stroke finds."""
    options = RollOptions()
    kept = {}
    grape, other = load_item("grape"), load_item("edamame")
    grasps = {item.name: plan_grasp(paper_robot, item, options.grasp) for item in (grape, other)}
    first = build_roll(paper_robot, grape, grasps["grape"], np.radians(50.0), "z", templates=kept)
    solve_roll_problem(first, options, options.max_iterations, retry=False)
    for item, degrees in ((other, 30.0), (grape, 30.0)):
        grasp = grasps[item.name]
        again = build_roll(paper_robot, item, grasp, np.radians(degrees), "z", templates=kept)
        assert again.template is first.template  # the same structure: not built again
        fresh = build_roll(paper_robot, item, grasp, np.radians(degrees), "z")
        assert fresh.template is not first.template
        solved = [
            solve_roll_problem(p, options, options.max_iterations, retry=False)[0]
            for p in (again, fresh)
        ]
        np.testing.assert_allclose(solved[0].x, solved[1].x, atol=1e-7)
        assert solved[0].iterations == solved[1].iterations


@pytest.mark.slow
def test_a_turn_beyond_one_stroke_states_the_reachable_angle(paper_robot):
    """About y there is no regrasp (the item would not stand tilted): one stroke or a
    refusal that states the stroke the limits allow."""
    grape = load_item("grape")
    grasp = plan_grasp(paper_robot, grape)
    with pytest.raises(PlanningError, match="beyond one stroke") as info:
        plan_roll(paper_robot, grape, np.radians(120.0), "y", grasp=grasp)
    err = info.value
    assert err.limit == "stroke" and err.needed == pytest.approx(np.radians(120.0))
    # the stated stroke is reachable (30 deg passes in test_roll), and a little more is not
    assert np.radians(30.0) <= err.allowed < np.radians(120.0)
    plan = plan_roll(paper_robot, grape, err.allowed, "y", grasp=grasp)
    # the plan check re-derives every row from the file, the shaft clearance (what binds the
    # grape about y, 50 degrees) and the rods' common spin (62 degrees without it) among them
    assert check_plan(plan) == []


@pytest.mark.slow
def test_a_multi_stroke_roll_puts_down_and_regrasps_and_holds_in_mujoco(paper_robot):
    """180 degrees about z is beyond one stroke for the cooked scallop (about 143): several
    strokes, with a put-down and a regrasp between them, in one plan that verifies whole."""
    plan = plan_roll(paper_robot, load_item("cooked_scallop"), np.pi, "z")
    assert check_plan(plan) == []
    phases = list(plan.phases)
    strokes = sum(1 for a, b in itertools.pairwise(phases) if a != "roll" and b == "roll")
    assert strokes >= 2 and phases.count("release") > 0 and phases.count("transit") > 0
    # between strokes the item stands on the support, carried by it alone
    resting = np.array([p == "transit" for p in phases])
    weight = plan.item["mass"] * 9.81
    np.testing.assert_allclose(plan.support_force[resting, 2], weight, rtol=1e-9)
    start = Rotation.from_quat(plan.object_quaternion[0], scalar_first=True)
    end = Rotation.from_quat(plan.object_quaternion[-1], scalar_first=True)
    assert np.degrees((end * start.inv()).magnitude()) == pytest.approx(180.0, abs=1e-6)
    result = verify_plan(paper_robot, plan)
    assert result.passed, result.reasons


def test_a_put_down_takes_over_the_strokes_last_state(paper_robot):
    """A stroke that a put-down follows and the grasp planned from its last knot are two
    problems solved apart; the grasp's scene (the contacts the stroke ended on) and the
    stroke's load of contact 0 alone make its lift end on the stroke's state: the same
    joints, forces, torsions, item and gripper, Newton-Euler fixing the rest."""
    from hashi_plan.primitives.roll.stroke import assemble_roll, solve_stroke
    from hashi_plan.primitives.roll.strokes import end_load, hand_over_scenes

    item = load_item("cooked_scallop")
    options = RollOptions()
    grasp = plan_grasp(paper_robot, item, options.grasp)
    problem = build_roll(paper_robot, item, grasp, np.radians(40.0), "z", put_down=True)
    values, info = solve_stroke(problem, options)
    rolled = assemble_roll(paper_robot, grasp, problem, values, info, options)
    put_down, regrasp = hand_over_scenes(paper_robot, item, options.grasp, rolled)
    held = plan_grasp(paper_robot, item, options.grasp, scene=put_down, end_load=end_load(rolled))
    assert check_plan(held) == []
    np.testing.assert_allclose(held.base_position[-1], rolled.base_position[-1], atol=1e-12)
    np.testing.assert_allclose(held.object_position[-1], rolled.object_position[-1], atol=1e-12)
    turn = Rotation.from_quat(held.object_quaternion[-1], scalar_first=True).inv() * (
        Rotation.from_quat(rolled.object_quaternion[-1], scalar_first=True)
    )
    assert turn.magnitude() < 1e-12
    for a, b in zip(held.sticks, rolled.sticks, strict=True):
        np.testing.assert_allclose(
            a.contact_surface_point[-1], b.contact_surface_point[-1], atol=1e-9
        )
        np.testing.assert_allclose(a.joints[-1], b.joints[-1], atol=1e-7)
        np.testing.assert_allclose(a.contact_force[-1], b.contact_force[-1], atol=1e-7)
        assert a.contact_torsion[-1] == pytest.approx(b.contact_torsion[-1], abs=1e-9)
    # the next grasp starts where the put-down leaves the gripper and the item
    reversed_start = held.base_position[0]
    following = plan_grasp(paper_robot, item, options.grasp, scene=regrasp)
    np.testing.assert_allclose(following.base_position[0], reversed_start, atol=1e-12)
    np.testing.assert_allclose(following.object_position[0], held.object_position[0], atol=1e-12)


def test_a_turn_faster_than_the_turn_rate_allows_is_refused_with_its_stroke(paper_robot):
    """About y there is no regrasp, so a turn the turn-rate bound forbids in one stroke is
    refused, with a stroke the bound and the limits allow; planned, that stroke's item turns
    no faster than the bound (the plan's angular velocities)."""
    from hashi_plan.primitives.roll.problem import largest_stroke

    grape = load_item("grape")
    grasp = plan_grasp(paper_robot, grape)
    options = RollOptions(max_turn_rate=0.4)
    with pytest.raises(PlanningError, match=r"above max_turn_rate 0\.4 rad/s") as info:
        plan_roll(paper_robot, grape, np.radians(30.0), "y", grasp=grasp, options=options)
    allowed = info.value.allowed
    assert largest_stroke(options) - np.radians(1.0) <= allowed <= largest_stroke(options)
    plan = plan_roll(paper_robot, grape, allowed, "y", grasp=grasp, options=options)
    rolling = np.array([p == "roll" for p in plan.phases])
    fastest = np.max(np.linalg.norm(plan.object_angular_velocity[rolling], axis=1))
    assert 0.95 * options.max_turn_rate < fastest <= options.max_turn_rate


@pytest.mark.slow
def test_a_roll_can_end_with_the_item_set_down_and_let_go(paper_robot):
    """Grasp, roll and put down in one plan: the cooked scallop's 180 degrees about z ends
    with its last stroke's put-down played backwards, the support carrying its weight, the
    sticks off it, and holds in MuJoCo. About y the contacts end at two heights, so a
    put-down is refused before anything is planned."""
    scallop = load_item("cooked_scallop")
    plan = plan_roll(paper_robot, scallop, np.pi, "z", options=RollOptions(put_down=True))
    assert plan.phases[-1] == "retreat" and "max_drill_rate" in plan.limits
    assert check_plan(plan) == []
    np.testing.assert_allclose(plan.support_force[-1], [0.0, 0.0, scallop.mass * 9.81], atol=1e-9)
    assert not plan.sticks[0].contact_active[-1] and not plan.sticks[1].contact_active[-1]
    result = verify_plan(paper_robot, plan)
    assert result.passed, result.reasons
    with pytest.raises(InputError, match="put_down needs a turn about z"):
        plan_roll(paper_robot, scallop, 0.3, "y", options=RollOptions(put_down=True))
