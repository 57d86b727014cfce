"""Flip: the no-slip turn on the support, the flip plans against the independent check and
MuJoCo, and refusals that name the binding limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import load_item
from hashi_plan.plan import load_plan
from hashi_plan.plan.check import Check, check_plan
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.flip.solve import plan_flip
from hashi_plan.primitives.flip.tumble import tumble_path
from hashi_plan.verify import verify_plan

YAW_90 = Rotation.from_euler("z", 90, degrees=True).as_matrix()


def _path(name: str, r_wi0=YAW_90, dt: float = 0.05):
    item = load_item(name)
    centre = np.array([0.0, 0.0, 0.5 * item.dimensions[2]])
    return item, tumble_path(item, r_wi0, centre, 0.0, dt=dt)


def test_a_round_profile_rolls_its_arc_length_and_a_cornered_one_pivots_on_its_corners():
    """Independent truths: a circle of radius R rolled by 180 degrees moves pi R at constant
    height; a rectangle turned over its corners moves half its perimeter, and during each
    quarter its centre keeps its distance from the corner it pivots on."""
    item, path = _path("sushi_roll")  # axis y turned onto world x: it rolls on its side
    radius = 0.5 * item.dimensions[0]
    np.testing.assert_allclose(path.centre[:, 1], -radius * path.theta, atol=1e-12)
    np.testing.assert_allclose(path.centre[:, 2], radius, atol=1e-12)
    item, path = _path("tuna_nigiri")
    b, c = 0.5 * item.dimensions[0], 0.5 * item.dimensions[2]  # yawed: x dimension along y
    assert path.stages == pytest.approx((0.5 * np.pi, np.pi))
    np.testing.assert_allclose(path.centre[-1], [0.0, -2 * (b + c), c], atol=1e-12)
    first = path.theta <= 0.5 * np.pi
    corner = np.array([0.0, -b, 0.0])
    np.testing.assert_allclose(
        np.linalg.norm(path.centre[first] - corner, axis=1), np.hypot(b, c), atol=1e-12
    )


@pytest.mark.parametrize("name", ["grape", "tuna_nigiri", "sushi_roll"])
def test_the_support_point_does_not_slip_and_the_rates_match_the_positions(name):
    """The material point on the support is at rest (v + w x (s - p) = 0), and the path's
    velocities and accelerations are the central differences of its positions and velocities
    (to second order in the step) away from the stage ends."""
    _, path = _path(name, dt=0.01)
    omega = np.outer(path.rate, [1.0, 0.0, 0.0])
    for ends in (path.support[:, 0], path.support[:, 1]):
        slip = path.velocity + np.cross(omega, ends - path.centre)
        assert np.max(np.abs(slip)) < 1e-9
    dt = np.diff(path.times)
    inner = np.flatnonzero(np.abs(path.rate[1:-1]) > 0.2) + 1
    inner = inner[np.isclose(dt[inner - 1], dt[inner])]
    h = dt[inner][:, None]
    velocity = (path.centre[inner + 1] - path.centre[inner - 1]) / (2 * h)
    acceleration = (path.velocity[inner + 1] - path.velocity[inner - 1]) / (2 * h)
    scale = np.max(np.abs(path.velocity))
    assert np.max(np.abs(velocity - path.velocity[inner])) < 2e-3 * scale
    assert np.max(np.abs(acceleration - path.acceleration[inner])) < 2e-2 * np.max(
        np.abs(path.acceleration)
    )


@pytest.fixture(scope="module")
def flips(paper_robot):
    """A round item rolled over (released, and held), and a block pivoted edge over edge."""
    roll = load_item("sushi_roll")
    plans = {end: plan_flip(paper_robot, roll, FlipOptions(end=end)) for end in ("place", "hold")}
    plans["block"] = plan_flip(paper_robot, load_item("silicone_0040"))
    return plans


@pytest.mark.parametrize("key", ["place", "hold", "block"])
def test_the_flip_turns_the_item_over_within_every_limit_and_holds_in_mujoco(
    paper_robot, flips, key
):
    plan = flips[key]
    end = "hold" if key == "hold" else "place"
    assert check_plan(plan) == []
    start = Rotation.from_quat(plan.object_quaternion[0], scalar_first=True)
    final = Rotation.from_quat(plan.object_quaternion[-1], scalar_first=True)
    turn = (final * start.inv()).as_rotvec()
    np.testing.assert_allclose(np.abs(turn), [np.pi, 0.0, 0.0], atol=1e-9)  # about the line
    lifted = plan.object_position[-1, 2] - plan.object_position[0, 2]
    assert lifted == pytest.approx(0.03 if end == "hold" else 0.0, abs=1e-9)
    assert np.linalg.norm(plan.support_force[-1]) == pytest.approx(
        0.0 if end == "hold" else plan.item["mass"] * 9.81, abs=1e-6
    )
    if key == "block":  # a cornered profile: two pivots, at rest standing on its end between
        assert plan.options["flip"]["line_offset"] > 0
        turning = np.flatnonzero([p == "flip" for p in plan.phases])[:-1]
        still = turning[np.linalg.norm(plan.object_angular_velocity[turning], axis=1) < 1e-12]
        assert len(still) == 1
        halfway = Rotation.from_quat(plan.object_quaternion[still[0]], scalar_first=True)
        assert (halfway * start.inv()).magnitude() == pytest.approx(0.5 * np.pi, abs=1e-9)
    result = verify_plan(paper_robot, plan)
    assert result.passed, result.reasons
    assert result.position_error < 0.010 and result.orientation_error < np.radians(20.0)


def test_the_socks_slide_in_torsion_against_the_spin_and_the_support_sticks(flips):
    """Checked here from the plan arrays, apart from the checker: where the item spins
    against a sock, its torsion is the sliding moment -mu_t f_n sign(w . n); the item's
    material point on the support is at rest."""
    plan = flips["place"]
    turning = np.array([p == "flip" for p in plan.phases])
    w = plan.object_angular_velocity[turning]
    for stick in plan.sticks:
        n = stick.contact_normal[turning]
        fn = np.einsum("ki,ki->k", stick.contact_force[turning], n)
        spin = np.einsum("ki,ki->k", w, n)
        assert np.all(fn > 0.04)
        moving = np.abs(spin) > 1e-12  # the last knot is at rest: static torsion
        assert np.sum(moving) >= len(spin) - 1
        expected = -np.sign(spin[moving]) * plan.item["torsional_friction"] * fn[moving]
        np.testing.assert_allclose(stick.contact_torsion[turning][moving], expected, atol=1e-9)
    lever = plan.support_point[turning] - plan.object_position[turning]
    slip = plan.object_velocity[turning] + np.cross(w, lever)
    assert np.max(np.abs(slip)) < 1e-9


def test_the_flip_file_round_trips_and_the_checker_catches_a_wrong_torsion(flips, tmp_path):
    plan = flips["place"]
    loaded = load_plan(plan.save(tmp_path / "flip.json"))
    np.testing.assert_array_equal(loaded.support_point, plan.support_point)
    np.testing.assert_array_equal(loaded.base_acceleration, plan.base_acceleration)
    assert check_plan(loaded) == []
    k = plan.phases.index("flip") + 5
    sticks = list(plan.sticks)
    torsion = sticks[0].contact_torsion.copy()
    torsion[k] = -torsion[k]
    sticks[0] = dataclasses.replace(sticks[0], contact_torsion=torsion)
    broken = check_plan(dataclasses.replace(plan, sticks=tuple(sticks)))
    assert {Check.SLIDING_TORSION, Check.MOMENT_BALANCE} <= {v.check for v in broken}


def test_the_least_normal_force_while_turning_is_rechecked(flips):
    """The sushi roll turns over pressed at its least normal force (it binds: the socks'
    torsion drags against the spin), which the file records and the re-check holds."""
    plan = flips["place"]
    turning = np.array([p == "flip" for p in plan.phases])
    least = min(
        np.min(np.einsum("ki,ki->k", s.contact_force, s.contact_normal)[turning & s.contact_active])
        for s in plan.sticks
    )
    assert least == pytest.approx(plan.limits["min_normal_force"], abs=1e-6)
    for force, reported in ((least + 1e-4, True), (least - 1e-4, False)):
        limits = {**plan.limits, "min_normal_force": force}
        lines = check_plan(dataclasses.replace(plan, limits=limits))
        assert any(p.check is Check.LEAST_NORMAL_FORCE for p in lines) == reported


def test_fatrop_and_ipopt_find_the_same_flip(paper_robot, flips):
    """Two solvers on one problem (laid out in stages for FATROP): the same optimum, to the
    solvers' tolerances (the least-determined forces are the last millinewtons of the release,
    where the objective is flattest)."""
    plan = plan_flip(paper_robot, load_item("sushi_roll"), FlipOptions(solver="fatrop"))
    assert plan.solver["flip"]["name"] == "fatrop" and check_plan(plan) == []
    for ours, theirs in zip(plan.sticks, flips["place"].sticks, strict=True):
        np.testing.assert_allclose(ours.contact_force, theirs.contact_force, atol=5e-4)
        np.testing.assert_allclose(ours.joints, theirs.joints, atol=2e-5)
    np.testing.assert_allclose(plan.support_force, flips["place"].support_force, atol=5e-4)


def test_refusals_name_the_binding_limit(paper_robot):
    with pytest.raises(PlanningError, match="support's friction") as grape:
        plan_flip(paper_robot, load_item("grape"))
    assert grape.value.limit == "support friction"
    assert grape.value.needed > grape.value.allowed
    with pytest.raises(PlanningError, match="too thin") as sashimi:
        plan_flip(paper_robot, load_item("salmon_sashimi"), FlipOptions(strategy="line"))
    assert sashimi.value.limit == "support clearance"
    with pytest.raises(PlanningError, match="slides before it turns") as scallop:
        plan_flip(paper_robot, load_item("cooked_scallop"))
    assert scallop.value.limit == "support friction" and scallop.value.needed > 1.0
    with pytest.raises(InputError, match="place"):
        plan_flip(paper_robot, load_item("sushi_roll"), FlipOptions(end="drop"))
    with pytest.raises(InputError, match="fatrop"):
        plan_flip(paper_robot, load_item("sushi_roll"), FlipOptions(solver="snopt"))


def test_a_kept_flip_problem_solves_as_one_built_for_its_flip(paper_robot):
    """A planner keeps one built flip per structure (the knots' contact modes, the item's
    shape) and solves every flip of it with new parameters. Solved for the potsticker, then
    for a heavier, slipperier, stiffer one with a longer line offset (the same structure), the
    kept problem finds what a problem built afresh finds, in as many iterations."""
    from hashi_plan.primitives.flip.problem import build_flip
    from hashi_plan.primitives.flip.setup import flip_setup
    from hashi_plan.primitives.flip.stroke import solve_flip

    item = load_item("potsticker")
    other = dataclasses.replace(
        item,
        mass=1.2 * item.mass,
        friction=0.9 * item.friction,
        contact_stiffness=1.3 * item.contact_stiffness,
    )
    kept = {}
    options = FlipOptions()
    setup = flip_setup(paper_robot, item, options)
    first = build_flip(paper_robot, item, setup.start, setup.track, options, templates=kept)
    before = solve_flip(first, "ipopt", options.max_iterations)[0]
    changed = dataclasses.replace(options, line_offset=1.1 * setup.line_offset)
    setup = flip_setup(paper_robot, other, changed)
    again = build_flip(paper_robot, other, setup.start, setup.track, changed, templates=kept)
    assert again.template is first.template
    fresh = build_flip(paper_robot, other, setup.start, setup.track, changed)
    assert fresh.template is not first.template
    solved = [solve_flip(p, "ipopt", options.max_iterations)[0] for p in (again, fresh)]
    np.testing.assert_allclose(solved[0].x, solved[1].x, atol=1e-9)
    assert solved[0].iterations == solved[1].iterations
    assert np.max(np.abs(solved[0].x - before.x)) > 1e-3  # a flip of its own, not the first
