"""The cradle: the pinch below a round item's centre, its normals carrying part of the weight.

Truths: the budget's closed form where the normals are opposite (the linear programme's
bounds either side of it), the static law of a symmetric pair of tilted normals, the convex
hull as SciPy computes it, the lying cylinder's circle (the line where its normal meets the
friction cone), and MuJoCo holding the item through the paper's transport.
"""

from __future__ import annotations

import dataclasses
import subprocess

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import load_item
from hashi_plan.plan.check import check_plan
from hashi_plan.planner import Planner
from hashi_plan.primitives.grasp.budget import extreme_points, squeeze_budget
from hashi_plan.primitives.grasp.cradle import cradle_height, normal_tilt
from hashi_plan.primitives.grasp.hold import CONE_SIDES, least_normal_forces
from hashi_plan.primitives.grasp.problem import GraspOptions, build_scene
from hashi_plan.primitives.grasp.shafts import shaft_margin
from hashi_plan.rack import Rack
from hashi_plan.verify import verify_plan

CRADLE = GraspOptions(strategy="cradle")
G = 9.81


def _squeeze(plan) -> float:
    return max(
        float(np.max(np.sum(s.contact_force * s.contact_normal, axis=1))) for s in plan.sticks
    )


def _opposite_closed_form(load, axis, mu, least):
    """The budget's closed form for opposite normals (a pinch): ``n0 - n1 = -along``, friction
    ``(n0 + n1) mu >= across``, both at least ``least``."""
    along = float(load @ axis)
    across = float(np.linalg.norm(load - along * axis))
    lead = -along
    n0 = max(0.5 * (across / mu + lead), lead + least, least)
    return max(n0, n0 - lead)


def test_the_programme_lies_between_the_cone_and_its_polygon_where_normals_oppose():
    """Each cone's polygon (:func:`~hashi_plan.primitives.grasp.hold._cone_rows`) has its
    sides ``mu / cos(pi / sides)`` from the normal and its corners ``mu / cos^2(pi / sides)``,
    so the programme's least force lies between the closed form at those two frictions."""
    rng = np.random.default_rng(3)
    normals = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    mu, least = 0.3, 0.15
    side, corner = mu / np.cos(np.pi / CONE_SIDES), mu / np.cos(np.pi / CONE_SIDES) ** 2
    for load in rng.normal(0.0, 0.3, (20, 3)):
        larger, _, _ = least_normal_forces(normals, load, mu, least)
        low = _opposite_closed_form(load, normals[1], corner, least)
        high = _opposite_closed_form(load, normals[1], side, least)
        assert low - 1e-9 <= larger <= high + 1e-9


@pytest.mark.parametrize("tilt_deg", [5.0, 15.0, 30.0])
def test_tilted_normals_carry_the_weight_by_the_static_law(tilt_deg):
    """Two normals tilted up by phi, symmetric, and a weight W: 2 f (sin phi + mu cos phi) >= W
    (the normals' vertical parts and the friction's), f the least each presses."""
    phi, mu, weight = np.radians(tilt_deg), 0.3, 0.5
    normals = np.array([[np.cos(phi), 0.0, np.sin(phi)], [-np.cos(phi), 0.0, np.sin(phi)]])
    larger, first, second = least_normal_forces(normals, np.array([0.0, 0.0, weight]), mu, 0.0)
    side, corner = mu / np.cos(np.pi / CONE_SIDES), mu / np.cos(np.pi / CONE_SIDES) ** 2
    low = weight / (2.0 * (np.sin(phi) + corner * np.cos(phi)))
    high = weight / (2.0 * (np.sin(phi) + side * np.cos(phi)))
    assert low - 1e-9 <= larger <= high + 1e-9
    assert first <= larger + 1e-9 and second <= larger + 1e-9


def test_the_least_squeeze_pushes_a_too_steep_cradle_up_and_no_forces_carry_it():
    """Past the cone (tan phi > mu) the least squeeze alone lifts a light item: 2 f_min
    (sin phi - mu cos phi) > W, and the programme finds no forces."""
    phi, mu, weight, least = np.radians(40.0), 0.1, 0.05, 0.15
    corner = mu / np.cos(np.pi / CONE_SIDES) ** 2
    assert 2 * least * (np.sin(phi) - corner * np.cos(phi)) > weight
    normals = np.array([[np.cos(phi), 0.0, np.sin(phi)], [-np.cos(phi), 0.0, np.sin(phi)]])
    assert np.isnan(least_normal_forces(normals, np.array([0.0, 0.0, weight]), mu, least)[0])


def test_extreme_points_are_the_convex_hulls_vertices():
    rng = np.random.default_rng(5)
    cloud = rng.normal(size=(40, 3))
    assert set(extreme_points(cloud)) == set(ConvexHull(cloud).vertices)
    # a lift's loads lie on a line, a transport's in a plane: the ends, the planar hull
    line = np.outer(rng.uniform(-1.0, 1.0, 15), [0.2, -0.1, 0.9]) + [0.0, 0.0, 0.3]
    ends = {int(np.argmin(line[:, 2])), int(np.argmax(line[:, 2]))}
    assert set(extreme_points(line)) == ends
    plane = np.column_stack([rng.normal(size=(30, 2)), np.full(30, 0.2)])
    assert set(extreme_points(plane)) == set(ConvexHull(plane[:, :2]).vertices)
    assert extreme_points(np.ones((4, 3))).tolist() == [0]


def test_a_line_below_the_centre_closes_level(paper_robot):
    """Along the normal, a tilted-up normal's open tip would start under the touching one; the
    cradle's tips close along the grasp line, at the touch's height (gripper z)."""
    item = load_item("sushi_roll")
    scene = build_scene(paper_robot, item, dataclasses.replace(CRADLE, line_height=0.011))
    for contact in scene.contacts:
        assert contact.open[2] == pytest.approx(contact.touch[2], abs=1e-12)
        assert contact.pre[2] == pytest.approx(contact.touch[2], abs=1e-12)
        assert np.linalg.norm(contact.open - contact.touch) == pytest.approx(0.012)
    centred = build_scene(paper_robot, item, GraspOptions())  # the pinch: along the normal
    for contact in centred.contacts:
        assert np.allclose(contact.open, contact.touch - 0.012 * contact.normal)


def test_a_grape_is_cradled_where_its_normal_meets_the_cone(paper_robot):
    """The grape, an ellipsoid of half width a across the grasp and half height c: the
    horizontal line z below its centre meets it where its normal tilts up by
    tan phi = -z a^2 / (c^2 x), x = a sqrt(1 - z^2 / c^2); at the cone's tan phi = mu / s
    (its rods still clear) z = -t c^2 / sqrt(a^2 + t^2 c^2)."""
    item = load_item("grape")
    a, c = 0.5 * item.dimensions[1], 0.5 * item.dimensions[2]  # its narrow side across
    t = item.friction / CRADLE.friction_margin
    height = cradle_height(paper_robot, item, CRADLE)
    assert height == pytest.approx(c - t * c**2 / np.sqrt(a**2 + t**2 * c**2), abs=2e-6)
    scene = build_scene(paper_robot, item, dataclasses.replace(CRADLE, line_height=height))
    assert normal_tilt(scene) == pytest.approx(np.arctan(t), abs=1e-3)
    assert shaft_margin(paper_robot, scene).margin > 0.0
    # the broccoli's rods bind first: the line is where they just clear it
    broccoli = load_item("broccoli")
    low = cradle_height(paper_robot, broccoli, CRADLE)
    for line, clear in ((low + 1e-5, True), (low - 1e-5, False)):
        moved = build_scene(paper_robot, broccoli, dataclasses.replace(CRADLE, line_height=line))
        assert (shaft_margin(paper_robot, moved).margin >= 0.0) is clear
        assert normal_tilt(moved) < np.arctan(broccoli.friction / CRADLE.friction_margin)


def test_the_cradle_squeezes_less_than_the_pinch_and_within_its_budget(paper_robot):
    planner, item = Planner(paper_robot), load_item("grape")
    cradle, pinch = planner.grasp(item, CRADLE), planner.grasp(item)
    assert cradle.options["strategy"] == "cradle" and check_plan(cradle) == []
    assert _squeeze(cradle) < 0.7 * _squeeze(pinch)
    # the budget is a necessary condition: the plan presses at least what it says
    options = dataclasses.replace(CRADLE, line_height=cradle.options["line_height"])
    scene = build_scene(paper_robot, item, options)
    assert squeeze_budget(paper_robot, scene, options).needed <= _squeeze(cradle) + 1e-9
    # at rest at the top, the static law: 2 f (sin phi + mu' cos phi) >= m g
    phi, mu = normal_tilt(scene), item.friction / CRADLE.friction_margin
    rest = min(float(s.contact_force[-1] @ s.contact_normal[-1]) for s in cradle.sticks)
    corner = mu / np.cos(np.pi / CONE_SIDES) ** 2
    assert 2.0 * rest * (np.sin(phi) + corner * np.cos(phi)) >= item.mass * G * (1 - 1e-6)


def test_a_cradle_is_refused_where_it_cannot_gain(paper_robot):
    planner = Planner(paper_robot)
    with pytest.raises(PlanningError) as box:
        planner.grasp("tuna_nigiri", CRADLE)
    assert box.value.limit == "scene" and "a box's sides run straight" in str(box.value)
    low = dataclasses.replace(load_item("edamame"), dimensions=(0.015, 0.010, 0.0091))
    with pytest.raises(PlanningError, match="gains nothing") as barely:  # centre 4.55 mm up
        planner.grasp(low, CRADLE)
    assert barely.value.limit == "scene"
    with pytest.raises(PlanningError) as lying:  # straight along its length: it would turn
        planner.grasp("sushi_roll", CRADLE)
    assert lying.value.limit == "scene" and "run straight along it" in str(lying.value)
    with pytest.raises(PlanningError) as flat:  # its centre lower than the socks may go
        planner.grasp("edamame", CRADLE)
    assert flat.value.limit == "support clearance"
    with pytest.raises(PlanningError) as rack:  # off a rack: the orthogonal grasp, the lift
        planner.grasp("grape", dataclasses.replace(CRADLE, rack=Rack(0.02, 0.025)))
    assert rack.value.limit == "scene"
    with pytest.raises(InputError):
        planner.grasp("grape", dataclasses.replace(CRADLE, wrist_tilt=0.3))
    verdict = planner.feasible("tuna_nigiri", CRADLE)
    assert not verdict.feasible and verdict.limit == "scene"


def test_the_command_line_cradles_and_refuses_a_bad_line(tmp_path):
    out = tmp_path / "cradle.json"
    run = subprocess.run(
        ["hashi-plan", "plan", "grasp", "--item", "grape", "--strategy", "cradle", "-o", str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "planned grasp (cradle) of grape" in run.stdout
    bad = tmp_path / "bad.json"
    run = subprocess.run(
        ["hashi-plan", "plan", "grasp", "--item", "grape", "--line-height", "-3", "-o", str(bad)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 2
    assert "--line-height must be a positive height, got -3 mm" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and not bad.exists()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["broccoli", "shrimp_medium"])
def test_mujoco_holds_a_cradle_through_the_transport(paper_robot, name):
    plan = Planner(paper_robot).grasp(name, dataclasses.replace(CRADLE, transport=True))
    assert check_plan(plan) == []
    verdict = verify_plan(paper_robot, plan)
    assert verdict.passed, verdict.reasons
