"""The vectorised feasibility query: each of its parts against its one-point twin, and its
verdicts against the one-candidate query's on a seeded sweep of every shipped item."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hashi_plan.errors import InputError, LimitError
from hashi_plan.items import Item, available_items, load_item, uniform_inertia
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.scene import default_item_yaw
from hashi_plan.primitives.core.stick_model import stick_function, wrench_function
from hashi_plan.primitives.core.surface import normals, supports, surface_exits
from hashi_plan.primitives.grasp.feasibility import grasp_feasibility
from hashi_plan.primitives.grasp.feasibility_many import grasp_feasibility_many
from hashi_plan.primitives.grasp.options import GraspOptions


def _item(shape: str, dimensions, axis: str = "z") -> Item:
    inertia = uniform_inertia(shape, dimensions, 0.01, axis)
    return Item("shape", shape, dimensions, 0.01, inertia, 0.5, 0.3, 5e-4, 2e3, 5.0, axis=axis)


SHAPES = [
    _item("box", (0.03, 0.02, 0.015)),
    _item("ellipsoid", (0.028, 0.018, 0.024)),
    _item("sphere", (0.02, 0.02, 0.02)),
    _item("cylinder", (0.04, 0.02, 0.02), axis="x"),
    _item("capsule", (0.02, 0.05, 0.02), axis="y"),
]


@pytest.fixture(scope="module")
def planner(paper_robot) -> Planner:
    return Planner(paper_robot)


@pytest.mark.parametrize("item", SHAPES, ids=lambda item: item.shape)
def test_the_surface_of_many_rays_is_the_surface_of_each(item):
    rng = np.random.default_rng(7)
    directions = rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    origin = 0.3 * item.half_extents * np.array([0.2, -0.4, 0.5])
    points = surface_exits(item, directions, origin)
    outward = normals(item, points)
    reach = supports(item, directions)
    for i, direction in enumerate(directions):
        point, normal = item.surface_point(direction, origin=origin)
        np.testing.assert_allclose(points[i], point, rtol=0, atol=1e-15)
        np.testing.assert_allclose(outward[i], normal, rtol=0, atol=1e-12)
        assert reach[i] == pytest.approx(item.support(direction), rel=1e-14)


def test_the_ik_verdict_of_each_row_is_the_error_ik_raises_for_it(paper_robot):
    rng = np.random.default_rng(3)
    for stick in (0, 1):
        kinematics = paper_robot.sticks[stick]
        tips = rng.uniform([-0.17, -0.17, -0.05], [0.17, 0.17, 0.3], size=(3000, 3))
        joints, failed = kinematics.ik_verdicts(tips)
        kinds = set()
        for tip, row, verdict in zip(tips, joints, failed, strict=True):
            try:
                expected = kinematics.ik(tip)
            except LimitError as err:
                assert verdict is type(err)
                kinds.add(type(err).__name__)
            else:
                assert verdict is None
                np.testing.assert_array_equal(row, expected)
        # the sweep meets every limit that binds first on this robot (its linkages close
        # wherever the stick reaches), so each branch of the verdicts is compared
        assert kinds == {"ReachError", "TravelLimitError", "ServoLimitError"}


def test_the_wrench_function_is_the_stick_functions_wrench(paper_robot):
    rng = np.random.default_rng(5)
    for stick in (0, 1):
        full, wrench = stick_function(paper_robot, stick), wrench_function(paper_robot, stick)
        for _ in range(5):
            x = np.array([0.02, *rng.uniform(-0.3, 0.3, 2)])
            force, normal, gravity = rng.normal(size=(3, 3))
            expected = full(x, np.zeros(3), force, 0.0, normal, gravity)[3]
            np.testing.assert_array_equal(wrench(x, force, normal, gravity), expected)


OPTIONS = {
    "default": GraspOptions(),
    "transport": GraspOptions(transport=True),
    "proof": GraspOptions(sensor_limit="proof", friction_margin=1.5),
    "far open": GraspOptions(open_distance=0.05),
    "high line": GraspOptions(support_clearance=0.02),
}


def test_the_vectorised_verdicts_are_the_one_candidate_verdicts(paper_robot):
    rng = np.random.default_rng(11)
    limits = set()
    for label, options in OPTIONS.items():
        for name in available_items():
            item = load_item(name)
            n = 10 if label == "default" else 4
            yaws = default_item_yaw(item) + rng.uniform(-0.5 * np.pi, 0.5 * np.pi, n)
            lines = rng.uniform(-0.6, 0.6, n)
            batch = grasp_feasibility_many(
                paper_robot, item, options, item_yaws=yaws, grasp_yaws=lines
            )
            for i in range(n):
                one = grasp_feasibility(
                    paper_robot,
                    item,
                    GraspOptions(**{**vars(options), "item_yaw": yaws[i], "grasp_yaw": lines[i]}),
                )
                many = batch.verdict(i)
                where = f"{label}: {name} yaw {yaws[i]:.3f} line {lines[i]:.3f}: {one.reason}"
                assert (many.feasible, many.limit) == (one.feasible, one.limit), where
                for ours, theirs in (
                    (many.least_squeeze, one.least_squeeze),
                    (many.allowed_squeeze, one.allowed_squeeze),
                ):
                    assert math.isnan(ours) == math.isnan(theirs), where
                    assert math.isnan(ours) or ours == pytest.approx(theirs, rel=1e-9), where
                limits.add(one.limit)
    # every stage of the query refused some candidate, so each was compared
    assert {
        None,
        "grasp line",
        "friction cone",
        "servo range",
        "sensor torque",
        "shaft clearance",
    } <= limits, limits


def test_the_planner_answers_many_poses_as_arrays(planner):
    yaws = np.radians([0.0, 90.0, 45.0])
    batch = planner.feasible_many("grape", item_yaws=yaws[:, None], grasp_yaws=[0.0, 0.2])
    assert len(batch) == 6 and batch.feasible.shape == (6,)
    np.testing.assert_array_equal(batch.item_yaws, np.repeat(yaws, 2))
    for i in range(6):
        one = planner.feasible(
            "grape", GraspOptions(item_yaw=batch.item_yaws[i], grasp_yaw=batch.grasp_yaws[i])
        )
        assert batch.verdict(i).limit == one.limit and batch.feasible[i] == one.feasible
    # no yaws given: the grasp's own, else the item's default
    own = planner.feasible_many("grape", GraspOptions(item_yaw=0.3, grasp_yaw=0.1))
    assert (own.item_yaws.tolist(), own.grasp_yaws.tolist()) == ([0.3], [0.1])
    default = planner.feasible_many("grape")
    assert default.item_yaws[0] == default_item_yaw(load_item("grape"))
    assert default.verdict(0).feasible == planner.feasible("grape").feasible


@pytest.mark.parametrize(
    ("yaws", "lines"),
    [([np.nan], 0.0), ([0.0, 1.0], [0.0, 1.0, 2.0]), ([], 0.0), ("north", 0.0)],
)
def test_bad_yaws_are_refused_with_one_line(planner, yaws, lines):
    with pytest.raises(InputError, match="item_yaws and grasp_yaws must"):
        planner.feasible_many("grape", item_yaws=yaws, grasp_yaws=lines)


def test_holding_still_in_closed_form_is_the_linear_programs_verdict():
    """Random half-turn symmetric contacts around random centres, normals tilted up to 40
    degrees off the horizontal, random friction: the closed form agrees with HiGHS on every
    one, and both verdicts occur."""
    from hashi_plan.primitives.grasp.hold import holds_still, holds_still_many

    rng = np.random.default_rng(2)
    n = 400
    com = np.array([0.001, -0.002, 0.15])
    reach = rng.uniform(0.004, 0.02, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    p0 = com + np.column_stack(
        [reach * np.cos(heading), reach * np.sin(heading), rng.uniform(-0.005, 0.005, n)]
    )
    tilt, off = rng.uniform(-0.7, 0.7, n), rng.uniform(-0.6, 0.6, n)
    inward = np.column_stack(
        [-np.cos(heading + off) * np.cos(tilt), -np.sin(heading + off) * np.cos(tilt), np.sin(tilt)]
    )
    half_turn = np.array([-1.0, -1.0, 1.0])
    points = np.stack([p0, com + half_turn * (p0 - com)])
    normals_ = np.stack([inward, half_turn * inward])
    load = np.array([0.0, 0.0, 0.05])
    verdicts = holds_still_many(points, normals_, com, load, 0.3, 2.5e-4)
    for i in range(n):
        one = holds_still(points[:, i], normals_[:, i], com, load, 0.3, 2.5e-4)
        assert verdicts[i] == one, i
    assert 0 < verdicts.sum() < n
    moved = points.copy()
    moved[1, :, 0] += 1e-3  # the second contact off its place: no symmetry to use
    with pytest.raises(ValueError, match="half-turn symmetric"):
        holds_still_many(moved, normals_, com, load, 0.3, 2.5e-4)
    with pytest.raises(ValueError, match="vertical load"):
        holds_still_many(points, normals_, com, np.array([0.01, 0.0, 0.05]), 0.3, 2.5e-4)
