"""The orthogonal grasp off a rack: its rows against their CasADi form, the raw scallop held
within the sensors' measuring range by statics, re-checked from the file and held in MuJoCo.

The independent truths: the item's statics with vertical normals (the lower contact carries the
weight and the upper one's squeeze), the sensor torque as the lower force times its lever, and
MuJoCo's collision detection between the sticks and the rails.
"""

from __future__ import annotations

import dataclasses
import subprocess

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.batch.request import parse_request
from hashi_plan.errors import InputError, PlanningError, StrategyError
from hashi_plan.items import load_item
from hashi_plan.plan.check import Check, check_plan
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.rows import Rows
from hashi_plan.primitives.grasp.knot import rack_rows
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.rack import Rack, rack_margins, rest_height
from hashi_plan.tasks import load_task
from hashi_plan.verify import verify_plan

RACK = Rack(slot=0.020, height=0.025)
ORTHOGONAL = GraspOptions(wrist_tilt=np.pi / 2, rack=RACK)
SOCK, ROD, LENGTH = 0.0035, 0.002, 0.162


def test_the_casadi_rack_rows_are_their_numpy_twin():
    tip, axis, r_wg = ca.SX.sym("tip", 3), ca.SX.sym("axis", 3), ca.SX.sym("r", 3, 3)
    base = ca.SX.sym("base", 3)
    q = {
        "rack_centre": RACK.centre[1] - base[1],
        "rack_band": 0.5 * RACK.slot - RACK.margin,
        "rack_floor": RACK.floor(0.0) + RACK.margin,
        "sock_radius": SOCK,
        "stick_radius": ROD,
        "stick_length": LENGTH,
    }
    rows = Rows()
    rack_rows(rows, q, tip, axis, r_wg, base[2], {"rack clearance": 0.0})
    _, ineq, lower, upper = rows.stacked(ca.SX(0, 1))
    assert np.all(lower == 0.0) and np.all(np.isinf(upper))
    rows_of = ca.Function("rows", [tip, axis, r_wg, base], [ineq])
    rng = np.random.default_rng(3)
    for _ in range(50):
        r = Rotation.from_rotvec(rng.normal(scale=0.3, size=3)).as_matrix()
        base_w = rng.uniform(-0.05, 0.05, 3)
        tip_g = rng.uniform(-0.1, 0.1, 3)
        axis_g = rng.normal(size=3)
        axis_g /= np.linalg.norm(axis_g)
        value = np.array(rows_of(tip_g, axis_g, r, base_w)).ravel()
        tip_w = base_w + r @ tip_g
        pivot_w = base_w + r @ (tip_g - LENGTH * axis_g)
        m = rack_margins(
            RACK, tip_w, pivot_w, support_height=0.0, sock_radius=SOCK, stick_radius=ROD
        )
        assert min(value[0], value[1]) == pytest.approx(m["sock"][0], abs=1e-12)
        assert min(value[3], value[4]) == pytest.approx(m["rod"][0], abs=1e-12)
        assert np.allclose([value[2], value[5]], m["floor"][0], atol=1e-12)


@pytest.fixture(scope="module")
def scallop(paper_robot):
    return Planner(paper_robot).grasp("raw_scallop", ORTHOGONAL)


def test_the_raw_scallop_rests_on_the_lower_stick_within_the_measuring_range(scallop):
    assert check_plan(scallop) == []
    lower, upper = scallop.sticks  # a quarter turn puts stick 0 under the item
    assert np.all(lower.tip[:, 2] < upper.tip[:, 2])
    lifted = np.array([p in ("lift",) for p in scallop.phases])
    still = lifted & (np.linalg.norm(scallop.object_acceleration, axis=1) < 1e-9)
    assert still.sum() >= 1
    weight = scallop.item["mass"] * 9.81
    up = lower.contact_force[still, 2] + upper.contact_force[still, 2]
    # held still with vertical normals: the two vertical forces carry the weight exactly,
    # the lower one the weight and the upper one's squeeze
    assert np.allclose(up, weight, rtol=1e-6)
    assert np.allclose(lower.contact_force[still, 2], weight - upper.contact_force[still, 2])
    assert np.all(-upper.contact_force[still, 2] >= scallop.limits["min_squeeze"] - 1e-9)
    # the lower sensor's torque about the level stick: the item's push down on the stick's
    # length and the sensor's offset (the sock's radius lies along the force: no lever), and
    # the rod's own weight at its centre (the sticks tilt by a few degrees: 2 %)
    geo = scallop.geometry
    lever = geo["l_c"] + geo["ft_sensor_offset"]
    rod = geo["rod_mass"] * 9.81 * (geo["ft_sensor_offset"] + geo["rod_centre"])
    torque = np.abs(lower.sensor_wrench[still, 3:]).max(axis=1)
    assert np.allclose(torque, lower.contact_force[still, 2] * lever + rod, rtol=0.02)
    peak = max(float(np.abs(s.sensor_wrench[:, 3:]).max()) for s in scallop.sticks)
    assert peak <= scallop.limits["sensor_torque_range"] + 1e-12
    assert scallop.limits["rack"] == RACK.record()


def test_mujoco_holds_the_scallop_clear_of_the_rails_and_sees_a_narrow_slot_hit(
    scallop, paper_robot
):
    verdict = verify_plan(paper_robot, scallop)
    assert verdict.passed, verdict.reasons
    assert verdict.run.fixture_contacts is not None and verdict.run.fixture_contacts.size == 0
    narrow = {**scallop.limits["rack"], "slot": 0.006}  # the socks are 7 mm across
    moved = dataclasses.replace(scallop, limits={**scallop.limits, "rack": narrow})
    found = {(f.check, f.stick) for f in check_plan(moved)}
    assert {(Check.RACK_SLOT, 0), (Check.RACK_SLOT, 1)} <= found
    hit = verify_plan(paper_robot, moved)
    assert not hit.passed and hit.run.fixture_contacts.size > 0
    assert any("a stick touched the rack's rails" in reason for reason in hit.reasons)


def test_the_pinch_refuses_the_scallop_and_a_flat_support_refuses_the_orthogonal_grasp(
    paper_robot,
):
    planner = Planner(paper_robot)
    with pytest.raises(PlanningError, match="sensor torque limit allows") as pinch:
        planner.grasp("raw_scallop")
    assert pinch.value.limit == "sensor torque"
    with pytest.raises(PlanningError, match=r"needs room beneath it \(a rack\)") as flat:
        planner.grasp("raw_scallop", GraspOptions(wrist_tilt=np.pi / 2))
    assert flat.value.limit == "support clearance"
    with pytest.raises(PlanningError, match="rack's rails or floor bind"):
        planner.grasp("raw_scallop", dataclasses.replace(ORTHOGONAL, rack=Rack(0.010, 0.025)))
    with pytest.raises(PlanningError, match=r"would fall into the 20\.0 mm slot") as falls:
        planner.grasp("edamame", ORTHOGONAL)  # 10 mm across
    assert falls.value.limit == "rack"
    with pytest.raises(InputError, match="wrist_tilt must lie within"):
        planner.grasp("raw_scallop", GraspOptions(wrist_tilt=2.0, rack=RACK))
    with pytest.raises(InputError, match="rack slot must be positive"):
        Rack(slot=0.0, height=0.02)


def test_the_command_line_and_the_task_file_take_a_rack(tmp_path):
    task = load_task("raw_scallop_rack")
    assert task.options.rack == RACK and task.options.strategy == "orthogonal"
    out = tmp_path / "rack.json"
    command = ["hashi-plan", "plan", "grasp", "--item", "raw_scallop", "--wrist-tilt", "90"]
    run = subprocess.run(
        [*command, "--rack", "20,25", "-o", str(out)], capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    run = subprocess.run(
        [*command, "--rack", "20", "-o", str(tmp_path / "bad.json")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 2 and "--rack takes the slot's width and the rails' height" in (
        run.stderr
    )
    assert not (tmp_path / "bad.json").exists()


def test_auto_takes_the_first_strategy_that_plans_and_else_lists_each_refusal(paper_robot):
    planner = Planner(paper_robot)
    auto = GraspOptions(strategy="auto", rack=RACK)
    scallop = planner.grasp("raw_scallop", auto)  # the pinch refused, the orthogonal plans
    assert scallop.options["strategy"] == "orthogonal"
    assert scallop.options["wrist_tilt"] == pytest.approx(np.pi / 2)
    grape = planner.grasp("grape", auto)  # the pinch first
    assert grape.options["strategy"] == "pinch" and grape.options["wrist_tilt"] == 0.0
    # held top and bottom, resting where it sinks between the rails' edges, it holds (planned
    # with its bottom on the rails' tops, 3.6 mm too high, it fell onto them and dropped)
    held = verify_plan(paper_robot, planner.grasp("grape", ORTHOGONAL))
    assert held.passed, held.reasons
    # the tuna nigiri: the pinch and the sock under it over the range, the shaft under it not
    # (tests/test_lift.py); without a rack every strategy refuses it
    with pytest.raises(StrategyError, match="no strategy grasps tuna_nigiri") as tuna:
        planner.grasp("tuna_nigiri", GraspOptions(strategy="auto"))
    assert list(tuna.value.refusals) == ["pinch", "cradle", "orthogonal", "lift"]
    assert tuna.value.refusals["cradle"].limit == "scene"  # a box: its sides are upright
    assert tuna.value.refusals["pinch"].limit == "sensor torque"
    with pytest.raises(PlanningError, match="sensor torque limit allows") as sock:
        planner.grasp("tuna_nigiri", ORTHOGONAL)
    assert sock.value.limit == "sensor torque"
    with pytest.raises(StrategyError) as bare:
        planner.grasp("raw_scallop", GraspOptions(strategy="auto"))  # no rack
    assert bare.value.refusals["orthogonal"].limit == "scene"
    # the feasibility query answers by the strategy too: the plan's squeeze, the same refusals
    on_rack = planner.feasible("raw_scallop", auto)
    assert on_rack.feasible and on_rack.least_squeeze == pytest.approx(
        float(np.max(scallop.sticks[0].contact_force[:, 2])), rel=1e-3
    )
    assert not planner.feasible("tuna_nigiri", GraspOptions(strategy="auto")).feasible
    assert planner.feasible("raw_scallop", GraspOptions(strategy="orthogonal")).limit == "scene"
    with pytest.raises(InputError, match="chooses the wrist's tilt"):
        planner.grasp("raw_scallop", GraspOptions(strategy="orthogonal", wrist_tilt=0.3))
    with pytest.raises(InputError, match="unknown grasp strategy"):
        planner.grasp("raw_scallop", GraspOptions(strategy="lasso"))


@pytest.mark.slow
def test_the_frozen_scallop_transports_off_a_rack(paper_robot):
    """The paper's failure (lubricious, 30 g): the pinch needs 2.5 N; the lower sock's normal
    carries it through the paper's transport instead, within the range, held in MuJoCo."""
    options = dataclasses.replace(ORTHOGONAL, transport=True)
    plan = Planner(paper_robot).grasp("frozen_scallop", options)
    peak = max(float(np.abs(s.sensor_wrench[:, 3:]).max()) for s in plan.sticks)
    assert peak <= plan.limits["sensor_torque_range"]
    verdict = verify_plan(paper_robot, plan)
    assert verdict.passed, verdict.reasons


def test_a_batch_request_carries_a_rack_or_a_container_and_a_push_refuses_them(paper_robot):
    mm = lambda v: {"value": v, "unit": "mm"}  # noqa: E731
    rack = parse_request(
        {"kind": "grasp", "item": "raw_scallop", "rack": {"slot": mm(20), "height": mm(25)}}, 1
    )
    assert rack.error is None and rack.task.options.rack == RACK
    box = {"width": mm(40), "depth": mm(40), "height": mm(30)}
    boxed = parse_request({"kind": "grasp", "item": "grape", "container": box}, 2)
    assert boxed.error is None and boxed.task.options.container.inner == (0.04, 0.04)
    lid = parse_request({"kind": "grasp", "item": "grape", "lid": True}, 3)
    assert "unknown keys ['lid']" in lid.error
    push = parse_request(
        {"kind": "push", "item": "salmon_sashimi", "push": {"distance": mm(30)}, "rack": {
            "slot": mm(20), "height": mm(25)}}, 4,
    )  # fmt: skip
    with pytest.raises(InputError, match="a push slides the item on the open support"):
        push.task.plan(paper_robot)


def _shaped(shape: str, dimensions, axis: str = "z"):
    return dataclasses.replace(
        load_item("grape"), shape=shape, dimensions=tuple(dimensions), axis=axis
    )


@pytest.mark.parametrize("offset", [0.0, 0.003, -0.002])
def test_a_curved_item_rests_sunk_into_the_slot_on_the_edges(offset):
    """Closed forms of the shadow's bottom at the rails' edges ``e`` (``w/2 -+ offset``): an
    ellipsoid's ``c sqrt(1 - e^2 / b^2)``, a cylinder lying along the slot's
    ``sqrt(r^2 - e^2)``, the higher edge's demand; a box rests on its bottom."""
    com = np.array([0.0, offset, 0.0])
    edges = np.array([0.5 * RACK.slot - offset, 0.5 * RACK.slot + offset])
    ellipsoid = _shaped("ellipsoid", (0.018, 0.028, 0.024))
    expected = np.max(0.012 * np.sqrt(1.0 - edges**2 / 0.014**2))
    assert rest_height(RACK, ellipsoid, np.eye(3), com) == pytest.approx(expected, abs=1e-9)
    turned = Rotation.from_euler("z", 90, degrees=True).as_matrix()  # its 18 mm across now
    wide = _shaped("ellipsoid", (0.040, 0.028, 0.024))
    expected = np.max(0.012 * np.sqrt(1.0 - edges**2 / 0.020**2))
    assert rest_height(RACK, wide, turned, com) == pytest.approx(expected, abs=1e-9)
    lying = _shaped("cylinder", (0.040, 0.030, 0.030), axis="x")
    expected = np.max(np.sqrt(0.015**2 - edges**2))
    assert rest_height(RACK, lying, np.eye(3), com) == pytest.approx(expected, abs=1e-9)
    box = _shaped("box", (0.030, 0.040, 0.010))
    assert rest_height(RACK, box, np.eye(3), com) == 0.005


def test_an_item_whose_bottom_lies_over_a_rail_rests_on_it():
    """Centred 12 mm off the slot's middle, a 50 mm sphere's lowest point is over a rail (and
    it still reaches the far edge, 22 mm away)."""
    sphere = _shaped("sphere", (0.050, 0.050, 0.050))
    assert rest_height(RACK, sphere, np.eye(3), np.array([0.0, 0.012, 0.0])) == pytest.approx(
        0.025, abs=1e-12
    )


def test_a_grape_planned_on_the_rack_rests_where_mujoco_settles_it(paper_robot):
    """Before the fix the plan put its centre 12 mm over the rails' tops (its bottom on them);
    MuJoCo settled it 6 mm lower, and it dropped."""
    plan = Planner(paper_robot).grasp("grape", GraspOptions(rack=RACK))
    settled = verify_plan(paper_robot, plan)
    early = settled.item_positions[np.searchsorted(settled.times, 0.0)]
    assert abs(early[2] - plan.object_position[0, 2]) < 0.5e-3  # the item's give, no more
    assert settled.passed, settled.reasons
