"""Trajectory IK: mink on the loop-closed MuJoCo model against the closed form."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.cli import run as run_cli
from hashi_plan.errors import InputError, LimitError
from hashi_plan.ik import IKConvergenceError, solve_mink_ik, trajectory_ik
from hashi_plan.ik.cross_check import cross_check_ik
from hashi_plan.items import load_item
from hashi_plan.primitives.grasp.solve import plan_grasp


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


def _axes_in_gripper(robot, joints):
    """Closed-form stick directions (pivot toward tip) in the gripper frame, ``(K, 2, 3)``."""
    axes = []
    for stick in (0, 1):
        q = joints[:, stick]
        pivot = np.column_stack([np.zeros((len(q), 2)), q[:, 0]])  # (0, 0, travel)
        along = robot.sticks[stick].fk(q) - pivot
        along /= np.linalg.norm(along, axis=1, keepdims=True)
        axes.append(along @ robot.pivot_in_gripper(stick)[:3, :3].T)
    return np.stack(axes, axis=1)


def test_stick_axis_task_jacobian_matches_central_differences(paper_robot):
    import mink

    from hashi_plan.ik.axis_task import StickAxisTask
    from hashi_plan.robot.configuration import actuated_configuration, close_loops, mujoco_qpos

    model = paper_robot.mj_model
    joints = np.array([[0.01, 0.12, -0.08], [0.02, -0.1, 0.15]])
    q0 = mujoco_qpos(
        paper_robot, close_loops(paper_robot, actuated_configuration(paper_robot, joints)).q
    )
    rng = np.random.default_rng(3)
    for stick in (0, 1):
        task = StickAxisTask(model, f"s{stick}_stick", cost=1.0)
        task.set_target(rng.normal(size=3))
        configuration = mink.Configuration(model, q0)
        jacobian = task.compute_jacobian(configuration)
        eps, numeric = 1e-6, np.zeros_like(jacobian)
        for i in range(model.nv):
            step = np.zeros(model.nv)
            step[i] = eps
            plus, minus = q0.copy(), q0.copy()
            mujoco.mj_integratePos(model, plus, step, 1.0)
            mujoco.mj_integratePos(model, minus, -step, 1.0)
            configuration.update(plus)
            e_plus = task.compute_error(configuration)
            configuration.update(minus)
            numeric[:, i] = (e_plus - task.compute_error(configuration)) / (2 * eps)
        np.testing.assert_allclose(jacobian, numeric, atol=1e-8)
        assert np.abs(jacobian).max() > 0.1  # the stick's own joints move it


def test_mink_meets_consistent_tip_and_axis_targets(paper_robot, grasp_tips):
    tips, joints = grasp_tips
    axes = _axes_in_gripper(paper_robot, joints)
    # the task's axis is the body z axis: check it against the closed form's pivot-to-tip
    result = solve_mink_ik(paper_robot, tips[::4], axes_in_gripper=axes[::4])
    assert result.tip_residual.max() < 5e-5 and result.axis_residual.max() < 1e-6
    np.testing.assert_allclose(result.joints, joints[::4], atol=5e-5)


def test_mink_costs_set_the_priority_between_conflicting_targets(paper_robot, grasp_tips):
    """Tips of one pose, axes of another: the heavier task wins."""
    tips, joints = grasp_tips
    other = joints[-1:] + np.array([[0.0, 0.06, -0.05], [0.0, -0.05, 0.06]])
    axes = _axes_in_gripper(paper_robot, other)
    favour_tips = solve_mink_ik(paper_robot, tips[-1:], axes_in_gripper=axes, axis_cost=1e-3)
    favour_axes = solve_mink_ik(
        paper_robot, tips[-1:], axes_in_gripper=axes, tip_cost=1e-3, axis_cost=1.0
    )
    assert favour_tips.tip_residual[0] < 0.1 * favour_axes.tip_residual[0]
    assert favour_axes.axis_residual[0] < 0.1 * favour_tips.axis_residual[0]


def test_mink_tracking_at_100_hz_keeps_within_the_servo_speeds(paper_robot):
    plan = plan_grasp(paper_robot, load_item("grape"))
    t = np.arange(plan.t[0], plan.t[-1], 0.01)
    r_wg = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()
    tips = np.stack(
        [
            np.column_stack(
                [
                    np.interp(t, plan.t, c)
                    for c in np.einsum("kji,kj->ki", r_wg, s.tip - plan.base_position).T
                ]
            )
            for s in plan.sticks
        ],
        axis=1,
    )
    closed = trajectory_ik(paper_robot, tips)
    result = solve_mink_ik(paper_robot, tips, rate=100.0, initial_joints=closed[0])
    assert np.all(result.iterations <= 1)  # one step a sample (none if already there)
    g = paper_robot.geometry
    speed = np.abs(np.diff(result.joints, axis=0)) * 100.0
    assert speed[..., 0].max() <= g.platform_speed * (1 + 1e-6)
    assert speed[..., 1:].max() <= g.horn_servo_speed * (1 + 1e-6)
    # one step a sample keeps up with a plan the servos can follow
    assert result.tip_residual.max() < 5e-5
    # and too fast a request is reported, not silently met: a jump from the first target to
    # the last, held for 1 s. The servos get there at their speed; the lag is the residual.
    jump = np.concatenate([tips[:1], np.repeat(tips[-1:], 100, axis=0)])
    lagging = solve_mink_ik(paper_robot, jump, rate=100.0, initial_joints=closed[0])
    speed = np.abs(np.diff(lagging.joints, axis=0)) * 100.0
    assert speed[..., 0].max() <= g.platform_speed * (1 + 1e-6)
    assert speed[..., 1:].max() <= g.horn_servo_speed * (1 + 1e-6)
    assert lagging.tip_residual[1] > 1e-3 and lagging.tip_residual[-1] < 5e-5
    assert lagging.loop_residual.max() < 1e-8  # the loops hold while it lags


def test_the_cross_check_finds_a_plans_ticks_and_a_disagreement(paper_robot, capsys):
    """``run --ik mink``'s check: mink's ticks for a grasp's tips are the plan's (0 apart);
    a plan whose stick 1 yaw goal is 3 ticks off at one knot is caught there, by 3 ticks on
    that servo alone, and stops the run."""
    plan = plan_grasp(paper_robot, load_item("grape"))
    check = cross_check_ik(paper_robot, plan)
    assert check.worst == 0 and check.tip_residual < 1e-8 and check.loop_residual < 1e-8
    ticks = plan.sticks[1].ticks.copy()
    ticks[20, 2] += 3
    stick = dataclasses.replace(plan.sticks[1], ticks=ticks)
    off = dataclasses.replace(plan, sticks=(plan.sticks[0], stick))
    check = cross_check_ik(paper_robot, off)
    assert check.ticks == (0, 0, 0, 0, 0, 3) and check.knot == 20
    assert not run_cli._ik_agrees(paper_robot, off)
    assert "DISAGREES: at most 3 tick(s) apart" in capsys.readouterr().out
