"""The optimiser's per-stick model against the closed form and the laws of statics."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import reachable_samples
from scipy.spatial.transform import Rotation

from hashi_plan.primitives.core.casadi_model import CasadiKinematics
from hashi_plan.primitives.core.stick_model import (
    rod_mass,
    shaft_stick_function,
    stick_function,
    tree_coordinates,
)
from hashi_plan.robot.configuration import joint_index

G = np.array([0.0, 0.0, 9.81])  # apparent gravity in the gripper frame (z down the sticks)


@pytest.fixture(scope="module", params=[0, 1])
def case(request, paper_robot):
    stick = request.param
    joints = paper_robot.sticks[stick].ik(reachable_samples(paper_robot, stick, 20, seed=21))
    return paper_robot, stick, stick_function(paper_robot, stick), joints


def _eval(fn, x, f=(0.0, 0.0, 0.0), tau=0.0, n=(1.0, 0.0, 0.0), xdot=(0.0, 0.0, 0.0)):
    return [np.asarray(v) for v in fn(x, np.asarray(xdot), np.asarray(f), tau, np.asarray(n), G)]


def _named(fn, args) -> dict:
    """``fn``'s outputs by name, as NumPy arrays."""
    out = fn.call(dict(zip(fn.name_in(), args, strict=True)))
    return {name: np.asarray(value).squeeze() for name, value in out.items()}


def test_tip_and_servo_angles_match_the_closed_form(case):
    robot, stick, fn, joints = case
    for q in joints:
        out = _eval(fn, tree_coordinates(robot, stick, q))
        tip = robot.tip_in_gripper(stick, robot.sticks[stick].fk(q))
        np.testing.assert_allclose(out[0].ravel(), tip, atol=1e-12)
        np.testing.assert_allclose(out[4].ravel(), q[1:], atol=1e-12)
        assert np.all(out[5] > 0)


def test_servo_torques_and_platform_force_are_the_jacobian_transpose(case):
    """Virtual work: tau = J^T (-f), J the closed-form tip Jacobian in the gripper frame."""
    robot, stick, fn, joints = case
    rng = np.random.default_rng(4)
    rot = robot.pivot_in_gripper(stick)[:3, :3]
    for q in joints[:8]:
        f = rng.normal(size=3)
        out = _eval(fn, tree_coordinates(robot, stick, q), f=f)
        jac = rot @ robot.sticks[stick].jacobian(q)
        expected = jac.T @ (-f)
        np.testing.assert_allclose(out[7].ravel(), expected[1:], rtol=1e-9, atol=1e-12)
        assert out[8].item() == pytest.approx(expected[0], abs=1e-12)


def test_torsion_torque_by_virtual_work_on_the_stick_rotation(case):
    """A pure moment M on the stick does work M . dphi, dphi from the stick's rotation."""
    robot, stick, fn, joints = case
    model = robot.pin_model
    q_sym = ca.SX.sym("q", 3)
    full = ca.SX.zeros(model.nq)
    for i, name in enumerate(("platform", "pivot_pitch", "pivot_yaw")):
        full[joint_index(robot, f"s{stick}_{name}")] = q_sym[i]
    rotation = ca.Function(
        "R", [q_sym], [CasadiKinematics(model).frame(full, f"s{stick}_stick").rotation]
    )
    n = np.array([0.6, 0.0, 0.8])
    q = joints[3]
    x = tree_coordinates(robot, stick, q)
    tau_n = 0.01
    torque = _eval(fn, x, tau=tau_n, n=n)[7].ravel()
    h = 1e-6
    for j in (1, 2):  # pitch, yaw servo: perturb the joint, follow the stick rotation
        dq = np.zeros(3)
        dq[j] = h
        xp, xm = tree_coordinates(robot, stick, q + dq), tree_coordinates(robot, stick, q - dq)
        r_rel = np.asarray(rotation(xp)) @ np.asarray(rotation(xm)).T
        dphi = (
            np.array(
                [r_rel[2, 1] - r_rel[1, 2], r_rel[0, 2] - r_rel[2, 0], r_rel[1, 0] - r_rel[0, 1]]
            )
            / 2
        )
        work_rate = (-tau_n * n) @ dphi / (2 * h)
        assert torque[j - 1] == pytest.approx(work_rate, rel=1e-5, abs=1e-12)


def test_sensor_wrench_balances_the_loads_below_it(case):
    """The wrench about the sensor equals the contact force and the rod's weight (statics)."""
    robot, stick, fn, joints = case
    x = tree_coordinates(robot, stick, joints[5])
    f, n, tau = np.array([0.3, -0.1, 0.2]), np.array([1.0, 0.0, 0.0]), 2e-4
    out = _eval(fn, x, f=f, tau=tau, n=n)
    tip, contact, wrench = out[0].ravel(), out[1].ravel(), out[3].ravel()
    r_s, p_s, axis = out[10], out[11].ravel(), out[9].ravel()
    np.testing.assert_allclose(contact, tip + robot.geometry.sock_radius * n, atol=1e-15)
    m_rod, centre = rod_mass(robot)
    pivot = p_s + robot.geometry.ft_sensor_offset * axis
    weight = m_rod * G
    force = r_s @ wrench[:3]
    torque = r_s @ wrench[3:]
    np.testing.assert_allclose(force, -f + weight, atol=1e-14)
    expected = np.cross(contact - p_s, -f) - tau * n + np.cross(pivot + centre * axis - p_s, weight)
    np.testing.assert_allclose(torque, expected, atol=1e-14)
    # a lateral 0.5 N at the tip loads the sensor by about 0.5 N * (l_c + h_ft)
    lateral = _eval(fn, x, f=np.array([0.0, 0.5, 0.0]))[3].ravel()[3:]
    lever = robot.geometry.stick_length + robot.geometry.ft_sensor_offset
    assert np.linalg.norm(lateral) == pytest.approx(0.5 * lever, rel=0.05)


def test_servo_rates_match_finite_differences(case):
    robot, stick, fn, joints = case
    q = joints[7]
    x = tree_coordinates(robot, stick, q)
    xdot = np.array([0.0, 0.3, -0.2])
    rate = _eval(fn, x, xdot=xdot)[6].ravel()
    h = 1e-6
    ahead = _eval(fn, x + h * xdot)[4].ravel()
    back = _eval(fn, x - h * xdot)[4].ravel()
    np.testing.assert_allclose(rate, (ahead - back) / (2 * h), atol=1e-8)


def test_tip_and_rod_velocities_match_finite_differences(case):
    """For a rate of every coordinate, platform included: the tip's velocity against central
    differences of the tip, and the rod's angular velocity in G against those of its rotation
    (the sensor frame's, fixed to the rod), log(R(x + h xdot) R(x - h xdot)^T) / 2h."""
    robot, stick, fn, joints = case
    rng = np.random.default_rng(8)
    h = 1e-6
    for q in joints[:6]:
        x = tree_coordinates(robot, stick, q)
        xdot = rng.normal(size=3) * np.array([0.01, 0.3, 0.3])  # [m/s, rad/s, rad/s]
        out, ahead, back = (
            _eval(fn, x, xdot=xdot),
            _eval(fn, x + h * xdot),
            _eval(fn, x - h * xdot),
        )
        velocity = out[12].ravel()
        np.testing.assert_allclose(velocity, (ahead[0] - back[0]).ravel() / (2 * h), atol=1e-9)
        assert np.linalg.norm(velocity) > 1e-3  # a motion, not a vanishing one
        omega = out[13].ravel()
        turn = (
            Rotation.from_matrix(np.asarray(ahead[10]))
            * Rotation.from_matrix(np.asarray(back[10])).inv()
        )
        np.testing.assert_allclose(omega, turn.as_rotvec() / (2 * h), atol=1e-8)
        assert np.linalg.norm(omega) > 1e-2


def _central(fn, args: tuple, output: str, columns, h: float = 1e-7) -> np.ndarray:
    """Central differences of ``fn``'s ``output`` over the coordinates ``columns`` of its
    first input (``args[0]``)."""
    x, rest = args[0], args[1:]
    steps = [np.eye(len(x))[j] * h for j in columns]
    value = lambda xx: _named(fn, (xx, *rest))[output]  # noqa: E731
    return np.column_stack([(value(x + dx) - value(x - dx)) / (2 * h) for dx in steps])


def test_shaft_contact_lies_on_the_rod_and_loads_the_sensor_on_its_shorter_lever(paper_robot):
    """A contact ``s`` up the rod: on the rod's surface there (``r_rod`` off the axis, ``s``
    from the tip along it); the sensor wrench is the statics of a force there; the servo
    torques are the virtual work of that point, by finite differences of its position and of
    the servo angles."""
    robot, g = paper_robot, paper_robot.geometry
    rng = np.random.default_rng(31)
    m_rod, centre = rod_mass(robot)
    for stick in (0, 1):
        sock, shaft = stick_function(robot, stick), shaft_stick_function(robot, stick)
        for q in robot.sticks[stick].ik(reachable_samples(robot, stick, 4, seed=32)):
            x = tree_coordinates(robot, stick, q)
            along = 0.02 + 0.03 * rng.random()
            f, n = rng.normal(size=3) * 0.3, np.array([1.0, 0.0, 0.0])
            args = (x, np.zeros(3), f, 0.0, n, G)
            out = _named(shaft, (*args, along))
            tip, axis = out["tip"], out["axis"]
            contact = tip - along * axis + g.stick_radius * n
            np.testing.assert_allclose(out["contact"], contact, atol=1e-15)
            np.testing.assert_allclose(tip, _named(sock, args)["tip"], atol=1e-15)  # same stick
            r_s, p_s = out["sensor_rotation"], out["sensor_origin"]
            pivot = p_s + g.ft_sensor_offset * axis
            expected = np.cross(contact - p_s, -f) + np.cross(
                pivot + centre * axis - p_s, m_rod * G
            )
            np.testing.assert_allclose(r_s @ out["wrench"][3:], expected, atol=1e-14)
            generalised = _central(shaft, (*args, along), "contact", range(3)).T @ (-f)
            assert out["platform_force"] == pytest.approx(generalised[0], abs=1e-8)
            big_theta = _central(shaft, (*args, along), "theta", (1, 2))
            np.testing.assert_allclose(
                out["servo_torque"],
                np.linalg.solve(big_theta.T, generalised[1:]),
                rtol=1e-5,
                atol=1e-9,
            )
    # a lateral 0.5 N 50 mm up the rod loads the sensor by about 0.5 N (l_c + h_ft - 50 mm)
    x = tree_coordinates(robot, 0, robot.sticks[0].ik(reachable_samples(robot, 0, 1, seed=33))[0])
    lateral = (x, np.zeros(3), np.array([0.0, 0.5, 0.0]), 0.0, np.array([1.0, 0, 0]), 0 * G, 0.05)
    torque = _named(shaft_stick_function(robot, 0), lateral)["wrench"][3:]
    lever = g.stick_length + g.ft_sensor_offset - 0.05
    assert np.linalg.norm(torque) == pytest.approx(0.5 * lever, rel=0.05)
