"""The sensors' room to squeeze along a plan: at each knot, the allowance added along both
contact normals brings the tightest of the twelve channels exactly to its headroom, as the
stick model's own wrench says."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.control.headroom import room, squeeze_per_newton
from hashi_plan.control.sensor import SensorModel
from hashi_plan.planner import Planner
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.primitives.core.stick_model import tree_coordinates, wrench_function
from hashi_plan.trials import PROTOCOLS


@pytest.mark.parametrize("item", ["sushi_roll", "potsticker"])
def test_the_allowance_brings_the_tightest_channel_to_its_headroom(paper_robot, item):
    plan = Planner(paper_robot).grasp(item, PROTOCOLS["transport"])
    base = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()  # (K, 3, 3)
    normals = np.stack(
        [np.einsum("kji,kj->ki", base, s.contact_normal) for s in plan.sticks], axis=1
    )
    gravity = np.einsum("kji,kj->ki", base, GRAVITY - plan.base_accelerations)
    headroom, sensor = 0.9, SensorModel()
    planned = np.stack([s.sensor_wrench for s in plan.sticks], axis=1)  # (K, 2, 6)
    slope = squeeze_per_newton(paper_robot, plan, normals, gravity)
    allowance = np.maximum(room(planned, slope, headroom * sensor.ranges), 0.0)
    lifted = plan.phases.index("lift")
    assert np.all(allowance >= 0.0) and np.all(np.isfinite(allowance))
    for k in range(lifted, len(plan.t)):
        readings = []
        for stick in (0, 1):
            model = wrench_function(paper_robot, stick)
            x = tree_coordinates(paper_robot, stick, plan.sticks[stick].joints[k])
            force = base[k].T @ plan.sticks[stick].contact_force[k]
            pressed = force + allowance[k] * normals[k, stick]
            # what the added squeeze adds to the plan's reading, by the full model
            added = np.asarray(model(x, pressed, normals[k, stick], gravity[k])).ravel() - (
                np.asarray(model(x, force, normals[k, stick], gravity[k])).ravel()
            )
            readings.append(plan.sticks[stick].sensor_wrench[k] + added)
        use = np.abs(np.array(readings)) / (headroom * sensor.ranges)
        if allowance[k] > 0.0:
            assert use.max() == pytest.approx(1.0, rel=1e-9)
        else:  # the plan itself reads past the headroom there
            assert np.max(np.abs(planned[k]) / (headroom * sensor.ranges)) >= 1.0 - 1e-12
