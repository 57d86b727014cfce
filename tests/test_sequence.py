"""Free moves between plans: a sock may end touching the item, never pressed into it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.errors import PlanningError
from hashi_plan.items import load_item
from hashi_plan.primitives.core.sequence import TOUCH_TOLERANCE, free_motion
from hashi_plan.primitives.grasp.solve import plan_grasp


@pytest.fixture(scope="module")
def grasp(paper_robot):
    return plan_grasp(paper_robot, load_item("grape"))


def _pushed(robot, plan, at: int, depth: float) -> np.ndarray:
    """Both sticks' joints with stick 0's tip moved ``depth`` [m] along its contact normal
    (into the item) from where it is at knot ``at``."""
    joints = np.stack([plan.sticks[k].joints[at] for k in (0, 1)])
    r_wg = Rotation.from_quat(plan.base_quaternion[at], scalar_first=True).as_matrix()
    tip_world = plan.sticks[0].tip[at] + depth * plan.sticks[0].contact_normal[at]
    tip_gripper = r_wg.T @ (tip_world - plan.base_position[at])
    joints[0] = robot.sticks[0].ik(robot.tip_in_mount(0, tip_gripper))
    return joints


@pytest.mark.parametrize(
    ("depth", "refused"), [(0.0, False), (0.5 * TOUCH_TOLERANCE, False), (1e-4, True)]
)
def test_a_close_may_end_touching_but_not_pressing(paper_robot, grasp, depth, refused):
    """The grasp's close, replayed as a free move from the end of the approach to the touch:
    ending on the surface passes (the sock's centre a sock radius from it, by the item's exact
    distance), ending 0.1 mm into it is refused for clearance."""
    pre, touch = grasp.phases.index("close"), grasp.phases.index("squeeze")
    start = np.stack([grasp.sticks[k].joints[pre] for k in (0, 1)])
    goal = _pushed(paper_robot, grasp, touch, depth)
    item = load_item("grape")
    if refused:
        with pytest.raises(PlanningError, match="would push stick 0's sock into the grape") as err:
            free_motion(paper_robot, start, goal, grasp, touch, item, phase="close", straight=True)
        assert err.value.limit == "clearance"
    else:
        move = free_motion(
            paper_robot, start, goal, grasp, touch, item, phase="close", straight=True
        )
        np.testing.assert_allclose(move.sticks[0].joints[-1], goal[0], atol=1e-12)
