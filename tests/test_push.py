"""The push: its statics against Newton's laws and Coulomb's, its contact against the item's
geometry, the plan against its re-check, and MuJoCo moving the item where the plan says.
"""

from __future__ import annotations

import dataclasses
import subprocess

import numpy as np
import pytest

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import load_item
from hashi_plan.plan.check import check_plan
from hashi_plan.primitives.push.problem import PushOptions
from hashi_plan.primitives.push.solve import plan_push
from hashi_plan.verify import verify_plan

G = 9.81


@pytest.fixture(scope="module")
def pushed(paper_robot):
    return plan_push(paper_robot, load_item("salmon_sashimi"), PushOptions(), distance=0.030)


def test_the_push_obeys_newton_and_coulomb_at_every_knot(pushed):
    assert check_plan(pushed) == []
    m, mu = pushed.item["mass"], pushed.item["support_friction"]
    f = pushed.sticks[0].contact_force
    fs = pushed.support_force
    # Newton: the sock's force and the support's carry the weight and the item's inertia
    assert np.allclose(f + fs + m * np.array([0.0, 0.0, -G]), m * pushed.object_acceleration)
    # Coulomb: while it moves the support's friction is mu N against the motion, the normal mg
    moving = np.linalg.norm(pushed.object_velocity, axis=1) > 1e-9
    assert moving.sum() > 30
    assert np.allclose(fs[:, 2], m * G)
    assert np.allclose(fs[moving, 0], -mu * m * G) and np.allclose(fs[:, 1], 0.0)
    # the sock pushes along the contact normal, horizontally, only while the push lasts
    push = np.array([p == "push" for p in pushed.phases])
    assert np.allclose(f[~push], 0.0) and np.allclose(f[:, 1:], 0.0) and np.all(f[push, 0] >= 0)
    # no net moment about the centre of mass (it neither turns nor tips)
    c = pushed.object_position
    moment = np.cross(pushed.sticks[0].contact_point - c, f) + np.cross(
        pushed.support_point - c, fs
    )
    assert np.allclose(moment, 0.0, atol=1e-9)
    # the item ends 30 mm along the push, turned by nothing
    assert np.allclose(pushed.object_position[-1] - pushed.object_position[0], [0.03, 0.0, 0.0])


def test_the_sock_pushes_the_trailing_side_through_the_centre_of_mass(pushed):
    # the slice lies with its 35 mm side along the push (its default yaw), so its trailing
    # side is 17.5 mm behind the centre; the sock touches it low, at its radius and the
    # clearance over the support
    k = pushed.phases.index("push")
    point = pushed.sticks[0].contact_surface_point[k]
    assert point[0] - pushed.object_position[k, 0] == pytest.approx(-0.0175, abs=1e-9)
    assert point[1] == pytest.approx(0.0, abs=1e-12)
    radius = pushed.geometry["sock_radius"]
    assert pushed.sticks[0].tip[k, 2] == pytest.approx(radius + 0.001, abs=1e-6)


def test_mujoco_slides_the_slice_where_the_plan_puts_it(pushed, paper_robot):
    verdict = verify_plan(paper_robot, pushed)
    assert verdict.passed, verdict.reasons
    moved = verdict.run.item_positions[-1] - verdict.run.item_positions[0]
    assert moved[0] == pytest.approx(0.030, abs=1e-3) and abs(moved[1]) < 1e-3


def test_pushes_the_contact_tipping_or_reach_forbid_are_refused(paper_robot):
    salmon = load_item("salmon_sashimi")
    with pytest.raises(PlanningError, match="friction cone") as round_item:
        plan_push(paper_robot, load_item("grape"), distance=0.03)  # its side slopes low down
    assert round_item.value.limit == "friction cone"
    # a thin fin stood on edge: 4 mm deep along the push, the push 4.5 mm up it
    fin = dataclasses.replace(salmon, dimensions=(0.004, 0.030, 0.030), support_friction=1.0)
    with pytest.raises(PlanningError, match="tips the salmon_sashimi over") as tipping:
        plan_push(paper_robot, fin, PushOptions(grasp=_yaw(0.0)), distance=0.03)
    assert tipping.value.limit == "tipping"
    with pytest.raises(PlanningError, match="raise it further") as tall:
        plan_push(paper_robot, load_item("tuna_nigiri"), distance=0.03)
    assert tall.value.limit == "shaft clearance"
    with pytest.raises(InputError, match="push turn must lie within"):
        plan_push(paper_robot, salmon, PushOptions(turn=2.0), distance=0.03)
    with pytest.raises(InputError, match=r"push distance must lie in \(0, 200\] mm"):
        plan_push(paper_robot, salmon, distance=-0.01)


def _yaw(yaw):
    from hashi_plan.primitives.grasp.options import GraspOptions

    return GraspOptions(item_yaw=yaw)


def test_the_command_line_and_the_task_file_push(tmp_path):
    out = tmp_path / "push.json"
    command = ["hashi-plan", "plan", "push", "--item", "salmon_sashimi", "-o"]
    run = subprocess.run(
        [*command, str(out), "--distance", "30"], capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    assert "planned push of salmon_sashimi by 30 mm" in run.stdout
    bad = tmp_path / "bad.json"
    for extra, message in (
        ([], "plan push needs --distance"),
        (["--distance", "30", "--turn", "120"], "push turn must lie within"),
        (["--distance", "30", "--solver", "ipopt"], "--solver does not apply"),
    ):
        run = subprocess.run([*command, str(bad), *extra], capture_output=True, text=True)
        assert run.returncode == 2 and message in run.stderr and not bad.exists()
    run = subprocess.run(
        ["hashi-plan", "run", "salmon_sashimi_push"], capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
