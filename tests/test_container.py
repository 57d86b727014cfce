"""A grasp from inside a container: the wall and rim rows against sampled sticks and their
CasADi form, the plan against its re-check and MuJoCo, the command line and task files.

The independent truths: points sampled on the sock's sphere and the rod's cylinder (their
distance to the walls by plain geometry), and MuJoCo's contacts with the walls (every part of
the sticks collides with them in the verification scene).
"""

from __future__ import annotations

import dataclasses
import json
import subprocess

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.container import Container, rim_crossing, wall_margins
from hashi_plan.errors import ConfigError, InputError, PlanningError
from hashi_plan.plan.check import Check, check_plan
from hashi_plan.plan.schema import plan_from_dict
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.rows import Rows
from hashi_plan.primitives.grasp.knot import container_rows
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.tasks import load_task
from hashi_plan.verify import verify_plan

BOX = Container(inner=(0.040, 0.040), height=0.030)
SOCK, ROD, LENGTH = 0.0035, 0.002, 0.162


def _random_sticks(rng, count):
    """Tips inside or near the box, below and above the rim, pointing down within 25 deg."""
    tips = np.column_stack(
        [rng.uniform(-0.02, 0.02, count), rng.uniform(-0.02, 0.02, count),
         rng.uniform(0.005, 0.045, count)]
    )  # fmt: skip
    tilt, heading = rng.uniform(0, np.radians(25), count), rng.uniform(0, 2 * np.pi, count)
    axes = np.column_stack(
        [np.sin(tilt) * np.cos(heading), np.sin(tilt) * np.sin(heading), -np.cos(tilt)]
    )
    return tips, axes


def _margins(tips, axes):
    return wall_margins(
        BOX, tips, axes, rim=BOX.height, sock_radius=SOCK, stick_radius=ROD, stick_length=LENGTH
    )


def _sampled_room(tip, axis):
    """The least room to the inner walls (less the margin) over points on the sock's sphere
    and on the rod's surface below the rim [m], by sampling."""
    rng = np.random.default_rng(7)
    sphere = rng.normal(size=(2000, 3))
    points = [tip + SOCK * sphere / np.linalg.norm(sphere, axis=1, keepdims=True)]
    if tip[2] < BOX.height:
        depth = (BOX.height - tip[2]) / -axis[2]  # along the axis from the tip up to the rim
        a = np.cross(axis, [1.0, 0.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(axis, a)
        # past the crossing by the rod's radius: the surface below the rim's plane reaches
        # up the axis that far on the rod's low side
        reach = depth + ROD * np.sqrt(1 - axis[2] ** 2) / -axis[2]
        s, phi = np.meshgrid(np.linspace(0, reach, 80), np.linspace(0, 2 * np.pi, 90))
        ring = ROD * (np.cos(phi)[..., None] * a + np.sin(phi)[..., None] * b)
        surface = (tip - s[..., None] * axis + ring).reshape(-1, 3)
        points.append(surface[surface[:, 2] <= BOX.height])  # what is below the rim
    points = np.concatenate(points)
    room = BOX.half - BOX.margin - np.abs(points[:, :2] - np.asarray(BOX.centre))
    return float(room.min())


def test_rim_crossing_lies_on_the_axis_at_the_rim_or_is_the_tip_above_it():
    rng = np.random.default_rng(0)
    tips, axes = _random_sticks(rng, 200)
    crossing = rim_crossing(tips, axes, BOX.height)
    below = tips[:, 2] < BOX.height
    assert np.allclose(crossing[below, 2], BOX.height, atol=1e-12)
    # on the line through the tip along the axis: the offset is parallel to it
    offset = crossing[below] - tips[below]
    assert np.allclose(np.cross(offset, axes[below]), 0.0, atol=1e-12)
    assert np.all(np.einsum("ki,ki->k", offset, axes[below]) <= 0.0)  # upward, toward the pivot
    assert np.array_equal(crossing[~below], tips[~below])


def test_the_wall_rows_are_sound_and_tight_against_sampled_socks_and_rods():
    rng = np.random.default_rng(1)
    tips, axes = _random_sticks(rng, 60)
    margins = _margins(tips, axes)
    for k in range(len(tips)):
        sampled = _sampled_room(tips[k], axes[k])
        rows = min(margins["sock"][k].min(), margins["rod"][k].min())
        # sound: every sampled point of the sock and the rod keeps at least what the rows say
        assert sampled >= rows - 1e-12
        # and no more conservative than the rod's ellipse over its circle, 1/cos(25 deg)
        assert sampled - rows <= ROD * (1 / np.cos(np.radians(25)) - 1) + 2e-5
    # the pivot: l_c up the axis from the tip
    assert np.allclose(margins["pivot"], tips[:, 2] - LENGTH * axes[:, 2] - BOX.height - BOX.margin)


def test_the_casadi_rows_are_their_numpy_twin():
    tip, axis, r_wg = ca.SX.sym("tip", 3), ca.SX.sym("axis", 3), ca.SX.sym("r", 3, 3)
    base = ca.SX.sym("base", 3)
    rows = Rows()
    q = {
        "container_centre": np.asarray(BOX.centre) - base[:2],
        "container_room": BOX.half - BOX.margin,
        "sock_radius": SOCK,
        "stick_radius": ROD,
        "rim": BOX.height,
        "container_margin": BOX.margin,
        "stick_length": LENGTH,
    }
    container_rows(rows, q, tip, axis, r_wg, base[2], {"container clearance": 0.0})
    _, ineq, lower, upper = rows.stacked(ca.SX(0, 1))
    assert np.all(lower == 0.0) and np.all(np.isinf(upper))
    rows_of = ca.Function("rows", [tip, axis, r_wg, base], [ineq])
    rng = np.random.default_rng(2)
    tips, axes = _random_sticks(rng, 50)
    down = np.diag([1.0, -1.0, -1.0])  # the gripper's z down, as a grasp holds it
    for k in range(len(tips)):
        base_w = np.array([rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), 0.2])
        r = Rotation.from_rotvec(rng.normal(scale=0.2, size=3)).as_matrix() @ down
        tip_g, axis_g = r.T @ (tips[k] - base_w), r.T @ axes[k]
        value = np.array(rows_of(tip_g, axis_g, r, base_w)).ravel()
        m = _margins(tips[k], axes[k])
        assert np.allclose(np.minimum(value[0:2], value[2:4]), m["sock"][0], atol=1e-12)
        assert np.allclose(np.minimum(value[4:6], value[6:8]), m["rod"][0], atol=1e-12)
        assert value[8] == pytest.approx(m["pivot"][0], abs=1e-12)


@pytest.fixture(scope="module")
def boxed(paper_robot):
    return Planner(paper_robot).grasp("grape", GraspOptions(container=BOX))


def test_a_grape_comes_out_of_its_box_from_above_and_over_the_rim(boxed, paper_robot):
    assert check_plan(boxed) == []  # (plan_grasp re-checks too)
    # the pinch's timeline: the descent happens within the approach
    pinch = Planner(paper_robot).grasp("grape")
    assert boxed.phases == pinch.phases and np.array_equal(boxed.t, pinch.t)
    for stick in boxed.sticks:
        # it starts with the socks the margin over the rim, and ends the lift 30 mm over it
        assert stick.tip[0, 2] == pytest.approx(BOX.height + BOX.margin + SOCK, abs=1e-9)
    bottom = boxed.object_position[-1, 2] - 0.5 * boxed.item["dimensions"][2]
    assert bottom == pytest.approx(BOX.height + 0.030, abs=1e-9)
    lift = boxed.phases.index("lift")
    assert np.ptp(boxed.object_position[:lift], axis=0).max() == 0.0  # at rest until then
    assert boxed.base_position[0, 2] > boxed.base_position[lift - 1, 2]  # the arm lowered it
    assert boxed.limits["container"] == BOX.record()
    # the file round trip keeps the container, and the re-check reads it
    again = plan_from_dict(json.loads(json.dumps(boxed.to_dict())))
    assert again.limits["container"] == BOX.record() and check_plan(again) == []


def test_mujoco_holds_the_grape_clear_of_the_walls_and_sees_a_narrower_box_hit(boxed, paper_robot):
    verdict = verify_plan(paper_robot, boxed)
    assert verdict.passed, verdict.reasons
    assert verdict.run.fixture_contacts is not None and verdict.run.fixture_contacts.size == 0
    # the same plan in a box 8 mm narrower: the open socks stand where its walls are
    narrow = {**boxed.limits["container"], "inner": [0.032, 0.040]}
    moved = dataclasses.replace(boxed, limits={**boxed.limits, "container": narrow})
    assert {(f.check, f.stick) for f in check_plan(moved)} == {
        (Check.CONTAINER_WALL, 0),
        (Check.CONTAINER_WALL, 1),
    }
    hit = verify_plan(paper_robot, moved)
    assert not hit.passed and hit.run.fixture_contacts.size > 0
    assert any("a stick touched the container's walls" in reason for reason in hit.reasons)


def test_impossible_boxes_are_refused_with_the_binding_limit(paper_robot):
    planner = Planner(paper_robot)
    with pytest.raises(PlanningError, match=r"leave 13\.00 mm") as narrow:
        planner.grasp("grape", GraspOptions(container=Container((0.030, 0.040), 0.030)))
    assert narrow.value.limit == "container wall"
    # the box 12 mm off to +x: the grape's -x side (9 mm) stands past its -x wall (8 mm)
    with pytest.raises(PlanningError, match=r"reaches 21\.0 mm from the container's centre"):
        planner.grasp(
            "grape", GraspOptions(container=Container((0.04, 0.04), 0.03, centre=(0.012, 0.0)))
        )
    with pytest.raises(PlanningError, match=r"reaches 21\.0 mm from the container's centre"):
        planner.grasp(
            "grape", GraspOptions(container=Container((0.04, 0.04), 0.03, centre=(-0.012, 0.0)))
        )
    with pytest.raises(PlanningError, match="walls or rim bind") as deep:
        planner.grasp("grape", GraspOptions(container=Container((0.040, 0.040), 0.2)))
    assert deep.value.limit == "container clearance"
    with pytest.raises(PlanningError, match="leaves the item in the container"):
        Planner(paper_robot).grasp(
            "grape", GraspOptions(transport=True, container=Container((0.04, 0.04), 0.25))
        )
    with pytest.raises(InputError, match="container height must be positive"):
        Container((0.04, 0.04), -0.01)
    with pytest.raises(InputError, match="a roll starts from an open-air grasp"):
        planner.roll("grape", 0.5, "z", dataclasses.replace(
            load_task("grape_roll").options, grasp=GraspOptions(container=BOX)
        ))  # fmt: skip


def test_the_command_line_and_the_task_file_take_a_container(tmp_path):
    task = load_task("grape_in_box")
    assert task.options.container == Container((0.040, 0.040), 0.030, wall=0.002)
    out = tmp_path / "box.json"
    command = ["hashi-plan", "plan", "grasp", "--item", "grape", "--container"]
    run = subprocess.run(
        [*command, "40,40,30", "-o", str(out)], capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    assert json.loads(out.read_text())["limits"]["container"]["inner"] == [0.04, 0.04]
    bad = tmp_path / "bad.json"
    for text, message in (
        ("40,x,30", "--container takes the inner width, depth and wall height"),
        ("30,40,30", "leave 13.00 mm"),
    ):
        run = subprocess.run(
            [*command, text, "-o", str(bad)], capture_output=True, text=True, check=False
        )
        assert run.returncode == 2 and message in run.stderr and "Traceback" not in run.stderr
        assert len(run.stderr.strip().splitlines()) == 1 and not bad.exists()


def test_a_task_files_container_table_is_checked(tmp_path):
    base = 'schema = "hashi-task/1"\nkind = "grasp"\nitem = "grape"\n[container]\n'
    cases = {
        'width = { value = 40.0, unit = "mm" }\n': "missing \\['depth', 'height'\\]",
        "width = 40.0\ndepth = 40.0\nheight = 30.0\n": "container.width must be a table",
        'width = { value = 40.0, unit = "mm" }\ndepth = { value = 40.0, unit = "mm" }\n'
        'height = { value = 30.0, unit = "mm" }\nlid = true\n': "unknown \\['lid'\\]",
        'width = { value = -4.0, unit = "mm" }\ndepth = { value = 40.0, unit = "mm" }\n'
        'height = { value = 30.0, unit = "mm" }\n': "inner width must be positive",
    }
    for body, message in cases.items():
        path = tmp_path / "box.toml"
        path.write_text(base + body)
        with pytest.raises(ConfigError, match=message):
            load_task(path)
