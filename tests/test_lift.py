"""The large-object lift: the item off a rack on the lower stick's shaft (a shelf).

Truths: the item's signed distance (the sock past its far side), the cantilever's stiffness
from the rod's modulus and radius (the item's settling), statics on the shorter lever (the
sensor torque), the re-check firing on a moved shelf, and MuJoCo holding the item with the
shaft colliding.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess

import numpy as np
import pytest

from hashi_plan.errors import InputError, StrategyError
from hashi_plan.items import load_item, signed_distance
from hashi_plan.plan.check import Check, check_plan
from hashi_plan.planner import Planner
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.grasp.budget import squeeze_budget
from hashi_plan.primitives.grasp.problem import GraspOptions, build_scene
from hashi_plan.rack import Rack
from hashi_plan.tasks import load_task
from hashi_plan.verify import verify_plan

RACK = Rack(slot=0.020, height=0.025)
LIFT = GraspOptions(strategy="lift", rack=RACK)
G = 9.81


@pytest.fixture(scope="module")
def scallop(paper_robot):
    return Planner(paper_robot).grasp("raw_scallop", LIFT)


def _cantilever(g, along: float) -> float:
    """The rod's stiffness under a load ``along`` up from the tip [N/m], from its modulus and
    radius: 3 E I / x^3, x the load's distance from the sensor's clamp."""
    inertia = math.pi * g.stick_radius**4 / 4.0
    arm = g.stick_length + g.ft_sensor_offset - along
    return 3.0 * g.stick_youngs_modulus * inertia / arm**3


def test_the_shelf_lies_under_the_item_with_its_sock_past_the_far_side(paper_robot):
    options = dataclasses.replace(LIFT, wrist_tilt=np.pi / 2, shelf=True)
    item = load_item("tuna_nigiri")
    scene = build_scene(paper_robot, item, options)
    shelf, top = scene.contacts
    g = paper_robot.geometry
    # the rod along the gripper's z, its axis a rod's radius under the lower face
    pivot = paper_robot.pivot_in_gripper(0)[:3, 3]
    axis_point = shelf.touch - shelf.along * np.array([0.0, 0.0, 1.0])
    assert axis_point[0] == pytest.approx(pivot[0], abs=1e-12)
    assert shelf.point - axis_point == pytest.approx(g.stick_radius * shelf.normal, abs=1e-12)
    # the sock past the far side by its radius and the rack's margin, and a rod's radius
    # under the lower face: the item's exact distance from it, to the edge between them
    tip_in_item = scene.item_rotation_in_gripper.T @ (shelf.touch - scene.com_in_gripper)
    half = 0.5 * np.asarray(item.dimensions)
    gap = signed_distance(item.shape, half, item.axis, tip_in_item)
    assert gap == pytest.approx(math.hypot(g.sock_radius + RACK.margin, g.stick_radius))
    # the platforms share the tips' difference along the sticks
    assert top.along == 0.0 and shelf.touch[2] - top.touch[2] == pytest.approx(shelf.along)


def test_the_budget_gives_each_contact_its_own_need_and_lever(paper_robot):
    """The lower contact carries the weight and the upper one's least squeeze; the shelf's
    allowance is the sock's times the ratio of their levers on the sensor (the load normal
    to both rods), the rod's own weight aside."""
    item = load_item("tuna_nigiri")
    orthogonal = dataclasses.replace(LIFT, wrist_tilt=np.pi / 2, strategy="orthogonal")
    lift = dataclasses.replace(orthogonal, strategy="lift", shelf=True)
    peak = 5.7735 * 0.030 / 1.0**2  # a minimum-jerk 30 mm lift in 1 s: 10 sqrt(3)/3 h / T^2
    for options in (orthogonal, lift):
        budget = squeeze_budget(paper_robot, build_scene(paper_robot, item, options), options)
        lower, upper = budget.stick_needed
        assert upper == pytest.approx(options.min_squeeze, abs=1e-12)
        assert lower == pytest.approx(item.mass * (G + peak) + options.min_squeeze, rel=2e-3)
    sock = squeeze_budget(paper_robot, build_scene(paper_robot, item, orthogonal), orthogonal)
    shelf = squeeze_budget(paper_robot, build_scene(paper_robot, item, lift), lift)
    along = build_scene(paper_robot, item, lift).contacts[0].along
    lever = paper_robot.geometry.stick_length + paper_robot.geometry.ft_sensor_offset
    ratio = shelf.stick_allowed[0]["sensor torque"] / sock.stick_allowed[0]["sensor torque"]
    assert ratio == pytest.approx(lever / (lever - along), rel=0.01)
    assert shelf.shortfall[0] == 0 and shelf.shortfall[2] <= shelf.shortfall[3]
    assert sock.shortfall[2] > sock.shortfall[3]  # the sock's lever is too long


def test_the_raw_scallop_rests_on_the_shaft_on_its_shorter_lever(scallop, paper_robot):
    assert check_plan(scallop) == []
    assert scallop.options["strategy"] == "lift" and scallop.limits["shelf"]["stick"] == 0
    lower, upper = scallop.sticks
    along = scallop.limits["shelf"]["along"]
    geo = scallop.geometry
    lifted = np.array([p == "lift" for p in scallop.phases])
    still = lifted & (np.linalg.norm(scallop.object_acceleration, axis=1) < 1e-9)
    assert still.sum() >= 1
    weight = scallop.item["mass"] * G
    assert np.allclose(lower.contact_force[still, 2] + upper.contact_force[still, 2], weight)
    # statics: the item's push on the rod (l_c + h_ft - s) from the sensor, and the rod's own
    # weight at its centre
    lever = geo["l_c"] + geo["ft_sensor_offset"] - along
    rod = geo["rod_mass"] * G * (geo["ft_sensor_offset"] + geo["rod_centre"])
    torque = np.abs(lower.sensor_wrench[still, 3:]).max(axis=1)
    assert np.allclose(torque, lower.contact_force[still, 2] * lever + rod, rtol=0.02)
    # the item settles onto the shelf by its dent and the rod's bending there: no lower
    # than it rested, as high as the arm rose less that
    bending = _cantilever(paper_robot.geometry, along)
    compliance = 1.0 / scallop.item["contact_stiffness"] + 1.0 / bending
    rise = scallop.base_position[:, 2] - scallop.base_position[0, 2]
    settled = rise - lower.contact_force[:, 2] * compliance
    height = scallop.object_position[:, 2] - scallop.object_position[0, 2]
    assert np.allclose(height[lifted], settled[lifted], atol=1e-9)
    assert np.all(height >= -1e-9)


def test_the_recheck_fires_on_a_shelf_moved_or_tilted(scallop):
    lower = scallop.sticks[0]
    k = int(np.flatnonzero(np.array(scallop.phases) == "lift")[3])
    up = lower.contact_normal[k]
    raised = lower.tip.copy()
    raised[k] += 0.001 * up  # 1 mm into the item
    moved = dataclasses.replace(
        scallop, sticks=(dataclasses.replace(lower, tip=raised), scallop.sticks[1])
    )
    found = {f.check for f in check_plan(moved) if f.stick == 0}
    assert {Check.CONTACT_ON_SHAFT, Check.SHELF_CLEARANCE} <= found
    # a shelf whose contact lies elsewhere on the rod than the file says
    elsewhere = {**scallop.limits["shelf"], "along": scallop.limits["shelf"]["along"] + 0.005}
    shifted = dataclasses.replace(scallop, limits={**scallop.limits, "shelf": elsewhere})
    found = {f.check for f in check_plan(shifted) if f.stick == 0}
    assert {Check.CONTACT_ON_SHAFT, Check.SENSOR_MODEL} <= found
    # the rod turned about its tip by 1 degree off the face
    tilted_normal = lower.contact_normal.copy()
    turn = np.radians(1.0)
    axis = lower.tip[k] - lower.sensor_origin[k]
    axis /= np.linalg.norm(axis)
    tilted_normal[k] = np.cos(turn) * up + np.sin(turn) * axis
    tilted = dataclasses.replace(
        scallop,
        sticks=(dataclasses.replace(lower, contact_normal=tilted_normal), scallop.sticks[1]),
    )
    assert Check.SHELF_PARALLEL in {f.check for f in check_plan(tilted) if f.stick == 0}


def test_auto_lifts_the_tuna_nigiri_that_the_pinch_and_the_sock_refuse(paper_robot):
    planner = Planner(paper_robot)
    tuna = planner.grasp("tuna_nigiri", GraspOptions(strategy="auto", rack=RACK))
    assert tuna.options["strategy"] == "lift" and check_plan(tuna) == []
    peak = max(float(np.abs(s.sensor_wrench[:, 3:]).max()) for s in tuna.sticks)
    assert peak <= tuna.limits["sensor_torque_range"] + 1e-12
    assert planner.feasible("tuna_nigiri", GraspOptions(strategy="auto", rack=RACK)).feasible
    with pytest.raises(StrategyError) as bare:
        planner.grasp("tuna_nigiri", GraspOptions(strategy="auto"))  # no rack
    assert list(bare.value.refusals) == ["pinch", "cradle", "orthogonal", "lift"]
    assert bare.value.refusals["lift"].limit == "scene"


def test_the_command_line_lifts_from_a_rack_and_refuses_without_one(tmp_path):
    out = tmp_path / "lift.json"
    run = subprocess.run(
        ["hashi-plan", "plan", "lift", "--item", "raw_scallop", "--rack", "20,25", "-o", str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "planned grasp (lift) of raw_scallop" in run.stdout
    bad = tmp_path / "bad.json"
    run = subprocess.run(
        ["hashi-plan", "plan", "lift", "--item", "raw_scallop", "-o", str(bad)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 2 and "it needs the item on a rack" in run.stderr
    assert not bad.exists()


@pytest.mark.slow
def test_mujoco_holds_the_scallop_on_the_shaft_and_reads_its_lever(scallop, paper_robot):
    verdict = verify_plan(paper_robot, scallop)
    assert verdict.passed, verdict.reasons
    assert verdict.run.fixture_contacts.size == 0
    # the held item's load on the lower sensor, at the end, as the plan has it
    planned = np.abs(scallop.sticks[0].sensor_wrench[-1, 3:]).max()
    measured = np.abs(verdict.run.wrenches[-1, 0, 3:]).max()
    assert measured == pytest.approx(planned, rel=0.05)


@pytest.mark.slow
def test_the_tuna_nigiri_transports_on_the_shaft(paper_robot):
    """Beyond the paper (whose pinch dropped it): the paper's transport protocol, within the
    sensors' measuring range, held in MuJoCo."""
    options = dataclasses.replace(LIFT, transport=True)
    plan = Planner(paper_robot).grasp("tuna_nigiri", options)
    assert check_plan(plan) == []
    verdict = verify_plan(paper_robot, plan)
    assert verdict.passed, verdict.reasons


def test_a_roll_and_a_flip_refuse_a_grasp_off_a_rack_or_on_the_shaft(paper_robot):
    """The roll and the flip start from a level open-air pinch: their in-hand models have
    no shelf and no rack."""
    planner = Planner(paper_robot)
    roll = load_task("grape_roll").options
    for grasp in (LIFT, GraspOptions(rack=RACK), GraspOptions(wrist_tilt=0.3)):
        with pytest.raises(InputError, match="a roll starts from"):
            planner.roll("grape", 0.5, "z", dataclasses.replace(roll, grasp=grasp))
        with pytest.raises(InputError, match="a flip"):
            planner.flip("sushi_roll", FlipOptions(grasp=grasp))
    # nor a cradle's, nor a line of the caller's: they place their own lines
    for grasp in (GraspOptions(strategy="cradle"), GraspOptions(line_height=0.01)):
        with pytest.raises(InputError, match="a roll"):
            planner.roll("grape", 0.5, "z", dataclasses.replace(roll, grasp=grasp))
        with pytest.raises(InputError, match="a flip"):
            planner.flip("sushi_roll", FlipOptions(grasp=grasp))
