"""The CasADi translation of the Pinocchio model, and the CasADi loop closure, against their
Pinocchio and NumPy twins."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from conftest import reachable_samples

from hashi_plan.primitives.core.casadi_model import CasadiKinematics
from hashi_plan.primitives.core.stick_casadi import servo_angles


def test_every_frame_matches_pinocchio_at_random_configurations(robot):
    model = robot.pin_model
    names = sorted({f.name for f in model.frames if f.type == pin.BODY})
    fk = CasadiKinematics(model).function(names)
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, model.nq)
        pin.framesForwardKinematics(model, data, q)
        out = fk(q)
        for index, name in enumerate(names):
            placement = data.oMf[model.getFrameId(name, pin.BODY)]
            np.testing.assert_allclose(np.array(out[2 * index]), placement.rotation, atol=1e-12)
            np.testing.assert_allclose(
                np.array(out[2 * index + 1]).ravel(), placement.translation, atol=1e-12
            )


def test_frame_jacobian_matches_pinocchio(paper_robot):
    model = paper_robot.pin_model
    q_sym = ca.SX.sym("q", model.nq)
    tip = CasadiKinematics(model).frame(q_sym, "s1_tip").translation
    jac = ca.Function("j", [q_sym], [ca.jacobian(tip, q_sym)])
    data = model.createData()
    q = np.random.default_rng(1).uniform(-0.5, 0.5, model.nq)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    frame = model.getFrameId("s1_tip", pin.BODY)
    expected = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:3]
    np.testing.assert_allclose(np.array(jac(q)), expected, atol=1e-12)


def test_servo_angles_match_the_numpy_closed_form(robot):
    kin = robot.sticks[0]
    tips = reachable_samples(robot, 0, 300, seed=2)
    joints = kin.ik(tips)
    u = kin.direction(joints)
    u_sym = ca.SX.sym("u", 3)
    theta_p, theta_y, margins = servo_angles(kin, u_sym)
    f = ca.Function("angles", [u_sym], [ca.vertcat(theta_p, theta_y), margins])
    got = np.array([np.array(f(ui)[0]).ravel() for ui in u])
    np.testing.assert_allclose(got, joints[:, 1:], atol=1e-12)
    assert all(np.all(np.array(f(ui)[1]) > 0) for ui in u[:20])


def test_servo_angle_gradient_matches_central_differences(paper_robot):
    kin = paper_robot.sticks[1]
    u_sym = ca.SX.sym("u", 3)
    theta_p, theta_y, _ = servo_angles(kin, u_sym)
    out = ca.vertcat(theta_p, theta_y)
    jac = ca.Function("j", [u_sym], [ca.jacobian(out, u_sym)])
    value = ca.Function("v", [u_sym], [out])
    u0 = kin.direction(kin.ik(reachable_samples(paper_robot, 1, 1, seed=3)))[0]
    h = 1e-6
    numeric = np.column_stack(
        [
            (np.array(value(u0 + h * e)) - np.array(value(u0 - h * e))).ravel() / (2 * h)
            for e in np.eye(3)
        ]
    )
    np.testing.assert_allclose(np.array(jac(u0)), numeric, atol=1e-7)


def test_unsupported_joint_types_are_refused():
    from hashi_plan.errors import ConfigError

    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(ConfigError, match="supported"):
        CasadiKinematics(model)
