"""Grasp planning: plans obey physics and limits; impossible grasps are refused with reasons."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import load_item
from hashi_plan.plan import PlanFileError, load_plan
from hashi_plan.plan.check import Check, check_plan
from hashi_plan.plan.phases import PHASES as PLAN_PHASES
from hashi_plan.primitives.core.scene import PHASES as GRASP_SCENE_PHASES
from hashi_plan.primitives.core.sequence import REVERSED
from hashi_plan.primitives.grasp.problem import GraspOptions, build_grasp
from hashi_plan.primitives.grasp.solve import plan_grasp, solve_grasp
from hashi_plan.verify import verify_plan

G = 9.81


@pytest.fixture(scope="module")
def grape_plans(paper_robot):
    item = load_item("grape")
    return {s: plan_grasp(paper_robot, item, GraspOptions(solver=s)) for s in ("ipopt", "fatrop")}


def _lifted(plan):
    return np.array([p in ("lift", "transport") for p in plan.phases])


def test_plan_passes_the_independent_recheck(grape_plans):
    for plan in grape_plans.values():
        assert check_plan(plan) == []
        assert plan.solver["status"] and plan.solver["iterations"] > 0


def test_sticks_carry_the_weight_once_lifted(grape_plans):
    plan = grape_plans["ipopt"]
    lifted = _lifted(plan)
    item = plan.item
    vertical = sum(s.contact_force[:, 2] for s in plan.sticks)
    expected = item["mass"] * (G + plan.object_acceleration[:, 2])
    np.testing.assert_allclose(vertical[lifted], expected[lifted], atol=1e-7)
    np.testing.assert_allclose(plan.support_force[lifted], 0.0, atol=1e-9)
    # Before contact the support carries the item alone.
    np.testing.assert_allclose(plan.support_force[0], [0.0, 0.0, item["mass"] * G], atol=1e-12)


def test_least_squeeze_is_what_friction_needs(grape_plans):
    """At lift-off the squeeze is the friction bound m (g + a) / (2 mu cos(pi/8) / s): the
    weight carried by friction alone, vertical, on a face of the 8-sided pyramid inscribed in
    the cone. No more (to the solver's tolerance), and not less (the pyramid allows no more
    tangential force on a face)."""
    plan = grape_plans["ipopt"]
    item, k = plan.item, plan.phases.index("lift") + 1
    mu = item["friction"] / plan.limits["friction_margin"] * np.cos(np.pi / 8)
    bound = item["mass"] * (G + plan.object_acceleration[k, 2]) / (2 * mu)
    for stick in plan.sticks:
        normal = np.einsum("i,i", stick.contact_force[k], stick.contact_normal[k])
        assert bound * (1 - 1e-7) <= normal <= bound * (1 + 1e-7)


def test_fatrop_and_ipopt_find_the_same_grasp(grape_plans):
    """From lift-off on physics fixes the forces; before it the squeeze ramp is shaped only by
    the weak force-rate penalty, so the two solvers agree there to their tolerance only."""
    a, b = grape_plans["ipopt"], grape_plans["fatrop"]
    lifted = _lifted(a)
    for sa, sb in zip(a.sticks, b.sticks, strict=True):
        np.testing.assert_allclose(sa.contact_force[lifted], sb.contact_force[lifted], atol=1e-5)
        np.testing.assert_allclose(sa.contact_force, sb.contact_force, atol=1e-3)
        # The free approach path is set by a weak rate penalty: it agrees to solver tolerance.
        np.testing.assert_allclose(sa.tip, sb.tip, atol=2e-5)


def test_ticks_and_limits_are_consistent(grape_plans, paper_robot):
    plan = grape_plans["ipopt"]
    for index, stick in enumerate(plan.sticks):
        back = paper_robot.ticks_to_joints(index, stick.ticks)
        resolution = [0.5 / s.ticks_per_unit for s in (paper_robot.servos.servo(index, r)
                      for r in ("linear", "pitch", "yaw"))]  # fmt: skip
        assert np.all(np.abs(back - stick.joints) <= np.array(resolution) + 1e-15)
        assert np.max(np.abs(stick.sensor_wrench[:, 3:])) <= plan.limits["sensor_torque"]


def test_a_joint_beyond_its_range_is_reported_not_raised(grape_plans, paper_robot):
    """The re-check reads any plan file: a yaw past its servo's range is a violation in the
    list, not an exception out of the kinematics, and it hides none of the stick's other
    checks: a force added at another knot is still found in the balance."""
    plan = grape_plans["ipopt"]
    joints = plan.sticks[0].joints.copy()
    joints[-1, 2] = paper_robot.sticks[0].yaw.limits[1] + 1e-6
    force = plan.sticks[0].contact_force.copy()
    k = plan.phases.index("lift") + 3
    force[k, 2] += 0.05
    sticks = (
        dataclasses.replace(plan.sticks[0], joints=joints, contact_force=force),
        plan.sticks[1],
    )
    problems = check_plan(dataclasses.replace(plan, sticks=sticks))
    ranges = [p for p in problems if p.check is Check.JOINT_RANGE]
    assert [(p.stick, p.detail, p.knot) for p in ranges] == [(0, "yaw", plan.knots - 1)]
    assert ranges[0].excess == pytest.approx(1e-6, rel=1e-6)
    balance = [p for p in problems if p.check is Check.FORCE_BALANCE]
    assert [p.knot for p in balance] == [k]


def test_plan_file_round_trip_and_tampering(grape_plans, tmp_path):
    plan = grape_plans["ipopt"]
    path = plan.save(tmp_path / "plan.json")
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]  # no temporary left behind
    loaded = load_plan(path)
    np.testing.assert_array_equal(loaded.sticks[1].contact_force, plan.sticks[1].contact_force)
    assert check_plan(loaded) == []
    doc = json.loads(path.read_text())
    assert doc["schema"] == "hashi-plan/1" and len(doc["t"]) == plan.knots
    k = plan.phases.index("lift") + 3
    doc["sticks"][0]["contact"]["force"][k][2] += 0.05  # a stick pulls 50 mN more upward
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(doc))
    problems = check_plan(load_plan(tampered))
    assert Check.FORCE_BALANCE in {p.check for p in problems}
    renamed = dict(doc, phases=["hover", *doc["phases"][1:]])
    tampered.write_text(json.dumps(renamed))
    with pytest.raises(PlanFileError, match=r"unknown phases \['hover'\]"):
        load_plan(tampered)
    doc["base"]["quaternion_wxyz"][0] = [1.0, 1.0, 0.0, 0.0]
    tampered.write_text(json.dumps(doc))
    with pytest.raises(PlanFileError, match="unit"):
        load_plan(tampered)
    with pytest.raises(PlanFileError, match="schema"):
        tampered.write_text(json.dumps({"schema": "other/1"}))
        load_plan(tampered)


def test_the_grasps_shafts_are_rechecked_from_the_file(grape_plans):
    """The file records where the grasp keeps its shafts out of the item; the re-check finds
    a shaft thicker than the gap there, by the excess thickness, through the grasp's phases."""
    grasp_line = {name for name, phase in PLAN_PHASES.items() if phase.grasp_line}
    # the grasp's, its reversal's, and the push's (whose sock's rod is held so too)
    assert grasp_line == set(GRASP_SCENE_PHASES) | set(REVERSED.values()) | {"push"}
    plan = grape_plans["ipopt"]
    heights = plan.limits["grasp_shaft_heights"]
    assert heights[0] == pytest.approx(plan.geometry["sock_radius"]) and heights[-1] > heights[0]

    def excess(radius):  # {(stick, height [mm]): excess [m]} of the shafts the check flags
        thick = dataclasses.replace(plan, geometry={**plan.geometry, "stick_radius": radius})
        found = {}
        for finding in check_plan(thick):
            if finding.check is Check.RODS_APART:  # a 15 mm rod is thicker than the gap, too
                continue
            assert finding.check is Check.SHAFT_CLEARANCE, finding  # nothing else is flagged
            height = re.fullmatch(r"([\d.]+) mm above the tip", finding.detail)[1]
            found[finding.stick, height] = finding.excess
        return found

    # a 15 mm shaft beside the 18 mm grape: every point on both sticks
    assert set(excess(0.015)) == {(k, f"{h * 1e3:.1f}") for k in (0, 1) for h in heights}
    # the excess grows with the radius one for one
    lower, upper = excess(0.005), excess(0.006)
    assert lower and set(lower) == set(upper)
    for key in lower:
        assert upper[key] - lower[key] == pytest.approx(1e-3, abs=1e-9)
    # a plan written before the heights were recorded is not held to them
    limits = {k: v for k, v in plan.limits.items() if k != "grasp_shaft_heights"}
    thick = dataclasses.replace(plan, geometry={**plan.geometry, "stick_radius": 0.015})
    flagged = {p.check for p in check_plan(dataclasses.replace(thick, limits=limits))}
    assert Check.SHAFT_CLEARANCE not in flagged


def test_the_sticks_apart_and_the_platform_force_are_rechecked(grape_plans, paper_robot):
    """The rods' least distance (here sampled along both) and the leadscrew's load (here the
    contact force along a finite-difference travel direction) bound what the re-check lets
    through, to within the sampling."""
    plan = grape_plans["ipopt"]
    s0, s1 = plan.sticks
    along = np.linspace(0.0, 1.0, 201)[:, None]  # sensor (0) to tip (1)
    rods = np.inf
    for k in range(plan.knots):
        rod0 = s0.sensor_origin[k] + along * (s0.tip[k] - s0.sensor_origin[k])
        rod1 = s1.sensor_origin[k] + along * (s1.tip[k] - s1.sensor_origin[k])
        rods = min(rods, np.min(np.linalg.norm(rod0[:, None] - rod1[None], axis=2)))

    def flagged(plan, what, stick=None):
        return [p for p in check_plan(plan) if p.check is what and p.stick == stick]

    def rod_radius(r):
        return dataclasses.replace(plan, geometry={**plan.geometry, "stick_radius": r})

    assert flagged(rod_radius(0.5 * rods + 1e-4), Check.RODS_APART)
    assert not flagged(rod_radius(0.5 * rods - 1e-4), Check.RODS_APART)
    # the platform's load: the contact force along the tip's motion per metre of travel
    loads = []
    for stick, trajectory in enumerate(plan.sticks):
        kin = paper_robot.sticks[stick]
        step = np.array([1e-6, 0.0, 0.0])
        travel_in_mount = (
            kin.fk(trajectory.joints + step) - kin.fk(trajectory.joints - step)
        ) / 2e-6
        r_wg = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()
        r_gm = np.asarray(plan.geometry["sticks"][stick]["pivot_in_gripper"])[:3, :3]
        travel = np.einsum("kij,jl,kl->ki", r_wg, r_gm, travel_in_mount)
        loads.append(np.max(np.abs(np.einsum("ki,ki->k", trajectory.contact_force, travel))))
    assert min(loads) > 0.01  # the sticks carry the grape's weight up the leadscrews
    for stick, load in enumerate(loads):
        tight = dataclasses.replace(plan, limits={**plan.limits, "platform_force": load - 1e-4})
        loose = dataclasses.replace(plan, limits={**plan.limits, "platform_force": load + 1e-4})
        assert flagged(tight, Check.PLATFORM_FORCE, stick)
        assert not flagged(loose, Check.PLATFORM_FORCE, stick)


def test_the_least_squeeze_is_rechecked_while_the_item_is_held_up(grape_plans):
    """Off the support each sock presses with at least the recorded least squeeze (the grape
    needs more for friction); a least squeeze in the file above what the plan presses is
    reported, one below it is not."""
    plan = grape_plans["ipopt"]
    up = np.array([p in ("lift", "transport") for p in plan.phases])
    least = min(
        np.min(np.einsum("ki,ki->k", s.contact_force, s.contact_normal)[up]) for s in plan.sticks
    )
    assert least >= plan.limits["min_squeeze"] == GraspOptions().min_squeeze
    for squeeze, reported in ((least + 1e-4, True), (least - 1e-4, False)):
        limits = {**plan.limits, "min_squeeze": squeeze}
        lines = check_plan(dataclasses.replace(plan, limits=limits))
        assert any(p.check is Check.LEAST_SQUEEZE for p in lines) == reported


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_warm_start_from_a_previous_plan_converges_faster(grape_plans, paper_robot, solver):
    plan = grape_plans[solver]
    options = GraspOptions(solver=solver)
    problem = build_grasp(paper_robot, load_item("grape"), options)
    warm = solve_grasp(paper_robot, problem, warm_start=plan)
    # Seeded at its own optimum the solver has almost nothing left to do.
    assert warm.solver["start"] == "solution"
    assert warm.solver["iterations"] <= 3 < plan.solver["iterations"]
    # The same optimum: to 1e-5 N where physics fixes the forces (lifted), to 1 mN on the
    # early squeeze ramp, which only the weak force-rate penalty shapes.
    lifted = _lifted(plan)
    warm_f, cold_f = warm.sticks[0].contact_force, plan.sticks[0].contact_force
    np.testing.assert_allclose(warm_f[lifted], cold_f[lifted], atol=1e-5)
    np.testing.assert_allclose(warm_f, cold_f, atol=1e-3)


def test_warm_start_after_a_change_reaches_the_changed_optimum(grape_plans, paper_robot):
    """Seeded with the grape's plan, the grasp of a grape 10 % heavier converges to the
    heavier grape's own cold optimum, in fewer iterations."""
    heavier = dataclasses.replace(load_item("grape"), mass=1.1 * load_item("grape").mass)
    cold = plan_grasp(paper_robot, heavier)
    problem = build_grasp(paper_robot, heavier, GraspOptions())
    warm = solve_grasp(paper_robot, problem, warm_start=grape_plans["ipopt"])
    assert warm.solver["start"] == "solution"
    assert warm.solver["iterations"] < cold.solver["iterations"]
    lifted = _lifted(cold)
    for stick in (0, 1):
        warm_f, cold_f = warm.sticks[stick].contact_force, cold.sticks[stick].contact_force
        np.testing.assert_allclose(warm_f[lifted], cold_f[lifted], atol=1e-5)

    # and the heavier grape needs more squeeze than the grape did
    def squeeze(plan):  # stick 0's normal force at the lifted knots [N]
        stick = plan.sticks[0]
        return np.einsum("ki,ki->k", stick.contact_force, stick.contact_normal)[lifted]

    assert np.all(squeeze(warm) > squeeze(grape_plans["ipopt"]))


@pytest.mark.slow
def test_a_failed_warm_start_is_solved_cold(grape_plans, paper_robot):
    """A seed the warm solve cannot recover from (1000 m of travel, 1000 rad, 1000 N, ...)
    costs a retry from the planner's own guess, not the plan; a seed that is not a number is
    refused."""
    plan = grape_plans["ipopt"]
    far = dict(plan.solver, nlp_x=[1e3] * len(plan.solver["nlp_x"]))
    problem = build_grasp(paper_robot, load_item("grape"), GraspOptions())
    retried = solve_grasp(paper_robot, problem, warm_start=dataclasses.replace(plan, solver=far))
    assert retried.solver["start"].startswith("solution failed (")
    assert retried.solver["start"].endswith("then cold")
    assert check_plan(retried) == []
    np.testing.assert_allclose(
        retried.sticks[0].contact_force, plan.sticks[0].contact_force, atol=1e-6
    )
    broken = dict(plan.solver, nlp_lam_g=[float("nan")] * len(plan.solver["nlp_lam_g"]))
    with pytest.raises(InputError, match=r"nlp_lam_g has [0-9]+ non-finite"):
        solve_grasp(paper_robot, problem, warm_start=dataclasses.replace(plan, solver=broken))


def test_a_failed_predictor_corrector_falls_back_to_the_line_search(
    grape_plans, paper_robot, monkeypatch
):
    """Cold, IPOPT tries Mehrotra's predictor-corrector first; held to 3 iterations (it needs
    about 12) it fails, and the safeguarded solve from the planner's guess reaches the same
    optimum: two algorithms, one plan."""
    from hashi_plan.primitives.grasp import solvers as grasp_solvers

    first = grape_plans["ipopt"]
    assert first.solver["start"] == "cold"
    monkeypatch.setattr(grasp_solvers, "PREDICTOR_CORRECTOR_ITERATIONS", 3)
    problem = build_grasp(paper_robot, load_item("grape"), GraspOptions())
    retried = solve_grasp(paper_robot, problem)
    assert retried.solver["start"] == (
        f"cold failed (Maximum_Iterations_Exceeded), then {grasp_solvers.SAFEGUARDED}"
    )
    assert check_plan(retried) == []
    for stick in (0, 1):
        np.testing.assert_allclose(
            retried.sticks[stick].contact_force[_lifted(first)],
            first.sticks[stick].contact_force[_lifted(first)],
            atol=1e-5,
        )


@pytest.mark.parametrize("name", ["tuna_nigiri", "frozen_scallop"])
def test_heavy_or_slippery_items_are_refused_by_the_sensor_torque(paper_robot, name):
    """The paper's two N/N items: friction needs more squeeze than the sensor torque range
    allows."""
    with pytest.raises(PlanningError) as info:
        plan_grasp(paper_robot, load_item(name))
    err = info.value
    assert err.limit == "sensor torque" and err.needed > err.allowed
    assert "needs" in str(err) and "allows" in str(err)
    item = load_item(name)
    # The bound itself: carrying m g by friction needs m g s / (2 mu) at each contact.
    margin = GraspOptions().friction_margin
    assert err.needed >= item.mass * G * margin / (2 * item.friction) * 0.999


def test_a_marginal_grasp_is_explained_by_the_elastic_problem(paper_robot):
    """At margin 1.6 the raw scallop passes the closed-form squeeze check but no solution
    exists: the elastic re-solve names the limit and by how much."""
    with pytest.raises(PlanningError) as info:
        plan_grasp(paper_robot, load_item("raw_scallop"), GraspOptions(friction_margin=1.6))
    err = info.value
    assert err.limit == "sensor torque" and err.needed > err.allowed == pytest.approx(0.125)
    assert "over by" in str(err)


def test_beyond_the_sensor_range_the_squeeze_is_capped_by_the_proven_load(paper_robot):
    """With ``sensor_limit="proof"`` the torque limit is half what the paper's hardness test
    put on a sensor: lateral readings 2.25 N apart over the three soft blocks, so at least
    4.5 N at the end of the authors' 168 mm stick. A pure squeeze at the tip then may reach
    half of 4.5 N, scaled by the two sticks' levers about the sensor (hardware-facts.md),
    which the frozen scallop's 2.5 N still exceeds."""
    offset = paper_robot.geometry.ft_sensor_offset
    lever_tested, lever_here = 0.168 + offset, paper_robot.geometry.stick_length + offset
    with pytest.raises(PlanningError) as info:
        plan_grasp(paper_robot, load_item("frozen_scallop"), GraspOptions(sensor_limit="proof"))
    err = info.value
    assert err.limit == "sensor torque" and err.needed > err.allowed
    # the allowance of a pure normal force; the rod's own weight loads the sensor a little
    assert err.allowed == pytest.approx(0.5 * 4.5 * lever_tested / lever_here, rel=2e-3)


@pytest.mark.parametrize("name", ["raw_scallop", "tuna_nigiri"])
def test_beyond_the_sensor_range_the_raw_scallop_and_the_tuna_nigiri_hold(paper_robot, name):
    """Refused within the measuring range, both grasp and hold in MuJoCo when the torque may
    pass it: their readings saturate (the plan records the range beside its limit)."""
    plan = plan_grasp(paper_robot, load_item(name), GraspOptions(sensor_limit="proof"))
    torque = max(float(np.max(np.abs(s.sensor_wrench[:, 3:]))) for s in plan.sticks)
    assert plan.limits["sensor_torque_range"] == 0.125 < torque <= plan.limits["sensor_torque"]
    assert check_plan(plan) == []
    result = verify_plan(paper_robot, plan)
    assert result.passed, result.reasons


def test_an_unknown_sensor_limit_is_refused(paper_robot):
    with pytest.raises(PlanningError, match="unknown sensor_limit 'overload'"):
        plan_grasp(paper_robot, load_item("grape"), GraspOptions(sensor_limit="overload"))


def test_a_line_outside_the_friction_cones_is_refused_for_friction(paper_robot):
    """The medium shrimp (an ellipsoid, 65 x 45 mm) turned 45 degrees off its narrow grasp:
    the line along x meets its surface where the normal is tilted beyond the cone."""
    item = load_item("shrimp_medium")
    options = GraspOptions(item_yaw=np.radians(45.0))
    with pytest.raises(PlanningError) as info:
        plan_grasp(paper_robot, item, options)
    err = info.value
    # The ellipse x^2/a^2 + y^2/b^2 = 1, met by the line through its centre at 45 degrees to
    # its axes: there the normal is along (cos/a^2, sin/b^2).
    a, b = 0.5 * item.dimensions[0], 0.5 * item.dimensions[1]
    normal = np.array([1.0 / a**2, 1.0 / b**2])
    tilt = np.arccos(normal @ np.array([1.0, 1.0]) / np.sqrt(2.0) / np.linalg.norm(normal))
    assert err.limit == "friction cone"
    assert err.needed == pytest.approx(tilt, abs=1e-9)
    assert err.allowed == pytest.approx(np.arctan(item.friction / options.friction_margin))
    assert "slips" in str(err) and err.status is None  # refused before any solve


def test_looser_margin_makes_the_marginal_grasp_feasible(paper_robot):
    plan = plan_grasp(paper_robot, load_item("raw_scallop"), GraspOptions(friction_margin=1.3))
    assert check_plan(plan) == []


def test_bad_options_are_refused(paper_robot):
    with pytest.raises(PlanningError, match="valid solvers"):
        plan_grasp(paper_robot, load_item("grape"), GraspOptions(solver="snopt"))
    with pytest.raises(PlanningError, match="friction_margin"):
        plan_grasp(
            paper_robot,
            load_item("grape"),
            dataclasses.replace(GraspOptions(), friction_margin=0.5),
        )
