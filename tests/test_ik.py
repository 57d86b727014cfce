"""Trajectory IK: mink on the loop-closed MuJoCo model against the closed form."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, LimitError
from hashi_plan.ik import IKConvergenceError, solve_mink_ik, trajectory_ik
from hashi_plan.items import load_item
from hashi_plan.ocp.solve import plan_grasp


@pytest.fixture(scope="module")
def grasp_tips(paper_robot):
    """Both tips of a grasp plan, in the gripper frame, and the plan's commanded joints."""
    plan = plan_grasp(paper_robot, load_item("sushi_roll"))
    r_wg = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()
    tips = np.stack(
        [np.einsum("kji,kj->ki", r_wg, s.tip - plan.base_position) for s in plan.sticks], axis=1
    )
    return tips, np.stack([s.joints for s in plan.sticks], axis=1)


def test_closed_form_reproduces_the_plans_joints(paper_robot, grasp_tips):
    tips, joints = grasp_tips
    np.testing.assert_allclose(trajectory_ik(paper_robot, tips), joints, atol=1e-12)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_mink_agrees_with_the_closed_form_on_a_grasp(paper_robot, grasp_tips, solver):
    """The issue's bar: 0.05 mm at the tips and 0.01 degree at the servos."""
    tips, _ = grasp_tips
    closed = trajectory_ik(paper_robot, tips)
    result = solve_mink_ik(paper_robot, tips, solver=solver)
    assert result.tip_residual.max() < 5e-5 and result.loop_residual.max() < 1e-8
    np.testing.assert_allclose(result.joints[..., 0], closed[..., 0], atol=5e-5)
    assert np.degrees(np.abs(result.joints[..., 1:] - closed[..., 1:]).max()) < 0.01
    # The FK of mink's joints puts the tips on target: an independent check of both.
    for stick in (0, 1):
        fk = paper_robot.tip_in_gripper(
            stick, paper_robot.sticks[stick].fk(result.joints[:, stick])
        )
        assert np.max(np.linalg.norm(fk - tips[:, stick], axis=1)) < 5e-5


def test_unreachable_targets_are_reported_by_both_methods(paper_robot, grasp_tips):
    tips, _ = grasp_tips
    far = tips[:3].copy()
    far[2, 0, 0] -= 0.08  # 8 cm outward: beyond the servo range
    with pytest.raises(LimitError, match="limit violated at row 2"):
        trajectory_ik(paper_robot, far)
    with pytest.raises(IKConvergenceError) as info:
        solve_mink_ik(paper_robot, far, max_iterations=30)
    assert info.value.index == 2 and info.value.residual > info.value.tolerance


def test_bad_requests(paper_robot, grasp_tips):
    tips, _ = grasp_tips
    with pytest.raises(InputError, match="valid methods"):
        trajectory_ik(paper_robot, tips, method="jacobian_transpose")
    with pytest.raises(InputError, match="valid"):
        solve_mink_ik(paper_robot, tips, solver="quadprog")
    with pytest.raises(InputError, match="shape"):
        trajectory_ik(paper_robot, tips[:, 0])
