"""The contact estimator: the stick model's wrench is linear in the contact force, the
estimate inverts it, and it reads MuJoCo's contact force from MuJoCo's sensors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.control import estimate_contact
from hashi_plan.control.sensor import SensorModel
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.primitives.core.stick_model import tree_coordinates, wrench_function
from hashi_plan.verify.simulate import verify_plan

JOINTS = np.array([[0.03, 0.05, -0.2], [0.02, -0.1, 0.15], [0.01, 0.2, 0.1]])


def test_the_wrench_is_linear_in_the_contact_force(paper_robot):
    """What the estimator's Jacobian rests on: w(f) = w(0) + J f exactly (J from unit forces),
    for random forces, normals and gravity."""
    rng = np.random.default_rng(8)
    for stick in (0, 1):
        wrench = wrench_function(paper_robot, stick)
        for joints in JOINTS:
            x = tree_coordinates(paper_robot, stick, joints)
            normal = rng.normal(size=3)
            normal /= np.linalg.norm(normal)
            gravity = rng.normal(size=3) * 9.81
            w0 = np.asarray(wrench(x, np.zeros(3), normal, gravity)).ravel()
            jacobian = np.column_stack(
                [np.asarray(wrench(x, axis, normal, gravity)).ravel() - w0 for axis in np.eye(3)]
            )
            force = rng.normal(size=3)
            direct = np.asarray(wrench(x, force, normal, gravity)).ravel()
            np.testing.assert_allclose(direct, w0 + jacobian @ force, rtol=0, atol=1e-14)


def test_the_estimate_inverts_the_stick_model(paper_robot):
    rng = np.random.default_rng(9)
    normals = np.tile([1.0, 0.0, 0.0], (len(JOINTS), 1))
    gravity = np.array([0.0, 0.0, 9.81])
    forces = rng.normal(size=(len(JOINTS), 3)) * 0.5
    for stick in (0, 1):
        wrench = wrench_function(paper_robot, stick)
        readings = np.array(
            [
                np.asarray(
                    wrench(tree_coordinates(paper_robot, stick, q), f, normals[0], gravity)
                ).ravel()
                for q, f in zip(JOINTS, forces, strict=True)
            ]
        )
        estimate = estimate_contact(paper_robot, stick, JOINTS, readings, normals, gravity, mu=0.5)
        np.testing.assert_allclose(estimate.force, forces, rtol=0, atol=1e-10)
        np.testing.assert_allclose(estimate.normal, forces[:, 0], atol=1e-10)
        tangential = np.hypot(forces[:, 1], forces[:, 2])
        np.testing.assert_allclose(estimate.tangential, tangential, atol=1e-10)
        expected_use = np.where(forces[:, 0] > 0, tangential / (0.5 * forces[:, 0]), np.inf)
        np.testing.assert_allclose(estimate.friction_use, expected_use, rtol=1e-9)


@pytest.mark.slow
def test_it_reads_mujocos_squeeze_from_mujocos_sensors(paper_robot):
    """The sushi roll held at the top of its lift: the estimate from the simulated F/T
    readings against MuJoCo's own contact normal force (a touch sensor on each sock), and
    from the readings as the real sensor would give them (1 kHz, whole counts, noise)."""
    planner = Planner(paper_robot)
    plan = planner.grasp("sushi_roll")
    run = verify_plan(paper_robot, plan).run
    held = (run.times > plan.t[-1] - 0.2) & (run.times <= plan.t[-1])
    base = Rotation.from_quat(plan.base_quaternion[-1], scalar_first=True).as_matrix()
    gravity = base.T @ GRAVITY  # at rest at the top
    for stick in (0, 1):
        normal = base.T @ plan.sticks[stick].contact_normal[-1]
        normals = np.tile(normal, (held.sum(), 1))
        estimate = estimate_contact(
            paper_robot, stick, run.joints[held, stick], run.wrenches[held, stick], normals,
            gravity, plan.item["friction"],
        )  # fmt: skip
        truth = run.squeeze[held, stick]
        assert np.mean(estimate.normal) == pytest.approx(np.mean(truth), rel=0.02)
        times, readings = SensorModel().read(run.times[held], run.wrenches[held, stick], seed=3)
        rows = np.searchsorted(run.times[held], times)
        counted = estimate_contact(
            paper_robot, stick, run.joints[held][rows, stick], readings, normals[rows],
            gravity, plan.item["friction"],
        )  # fmt: skip
        # the torque channels resolve about 1.2 mN of tip force a count
        assert np.std(counted.normal) < 0.003
        assert np.mean(counted.normal) == pytest.approx(np.mean(truth), rel=0.02)
