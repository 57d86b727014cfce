"""The flip of a flat item in two quarter turns with a regrasp: where the lines go, the plan's
contact-mode sequence, MuJoCo, the refusals; and the free moves it is joined by."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import load_item
from hashi_plan.plan.check import check_plan
from hashi_plan.primitives.core.sequence import free_motion
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.flip.regrasp import line_height, second_line
from hashi_plan.primitives.flip.setup import flip_setup
from hashi_plan.primitives.flip.solve import plan_flip
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.verify import verify_plan


@pytest.fixture(scope="module")
def slice_flip(paper_robot):
    return plan_flip(paper_robot, load_item("salmon_sashimi"))


def test_the_two_lines_sit_on_either_side_of_the_standing_slice(paper_robot):
    """By hand, for the 90 x 35 x 5 mm slice with its long side on the line: the lines are
    3.5 + 1 mm (sock and clearance) to 5 mm high as it lies, so 4.75 mm; set 17.5 - 3.5 mm
    toward the far end. Standing (a quarter turn about x, (y, z) -> (-z, y)), the first is
    2.25 mm on one side of the mid-plane, 31.5 mm up, and the second, its mirror in time, the
    same height on the other side."""
    grasp = GraspOptions()
    item = load_item("salmon_sashimi")
    assert line_height(paper_robot, item, np.eye(3), grasp) == pytest.approx(4.75e-3)
    across, height = second_line(paper_robot, item, np.eye(3), np.pi, 0.014, grasp)
    assert across == pytest.approx(2.25e-3, abs=1e-12)
    assert height == pytest.approx(31.5e-3, abs=1e-12)
    with pytest.raises(PlanningError, match="tall") as thin:
        line_height(paper_robot, item, np.eye(3), GraspOptions(support_clearance=2e-3))
    assert thin.value.needed > thin.value.allowed


def test_a_slice_flips_by_a_regrasp_and_holds_in_mujoco(paper_robot, slice_flip):
    plan = slice_flip
    assert plan.options["flip"]["strategy"] == "regrasp" and check_plan(plan) == []
    assert len(plan.options["flip"]["strokes"]) == 2
    turned = Rotation.from_quat(plan.object_quaternion[-1], scalar_first=True) * (
        Rotation.from_quat(plan.object_quaternion[0], scalar_first=True).inv()
    )
    np.testing.assert_allclose(turned.as_rotvec(), [np.pi, 0.0, 0.0], atol=1e-9)
    # between the strokes: socks off, the slice standing a quarter turn over on the support,
    # which carries all its weight, while the arm moves the gripper across its thickness
    moving = [k for k, p in enumerate(plan.phases) if p == "transit"]
    assert moving
    for k in moving:
        assert not plan.sticks[0].contact_active[k] and not plan.sticks[1].contact_active[k]
        standing = Rotation.from_quat(plan.object_quaternion[k], scalar_first=True)
        np.testing.assert_allclose(standing.as_rotvec(), [0.5 * np.pi, 0.0, 0.0], atol=1e-9)
        np.testing.assert_allclose(plan.support_force[k], [0.0, 0.0, 0.013 * 9.81], atol=1e-3)
    shift = plan.base_position[moving[-1]] - plan.base_position[moving[0] - 1]
    np.testing.assert_allclose(np.abs(shift), [0.0, 4.5e-3, 0.0], atol=1e-9)
    verdict = verify_plan(paper_robot, plan)
    assert verdict.passed, verdict.reasons
    # and it really stood between the strokes
    t = plan.t[moving[len(moving) // 2]]
    quaternion = verdict.run.item_quaternions[np.searchsorted(verdict.run.times, t)]
    tilt = Rotation.from_quat(quaternion, scalar_first=True).magnitude()
    assert abs(tilt - 0.5 * np.pi) < np.radians(5.0)


def test_holding_the_flipped_slice_is_refused_with_the_squeeze_it_needs(paper_robot):
    """Hung on its second line, 14 mm off its centre, the 13 g slice needs the socks' static
    torsion, (0.5 mm / margin 2) per sock, to carry m g 14 mm."""
    with pytest.raises(PlanningError, match="damage limit") as held:
        plan_flip(paper_robot, load_item("salmon_sashimi"), FlipOptions(end="hold"))
    assert held.value.limit == "damage force"
    assert held.value.needed == pytest.approx(0.013 * 9.81 * 0.014 / (2 * 0.25e-3), rel=1e-6)
    assert held.value.allowed == 2.0


def test_a_regrasp_is_refused_where_it_cannot_help(paper_robot):
    with pytest.raises(PlanningError, match="quarter turn") as quarter:
        plan_flip(
            paper_robot, load_item("salmon_sashimi"), FlipOptions(strategy="regrasp", angle=1.5)
        )
    assert quarter.value.limit == "flip strategy"
    with pytest.raises(PlanningError, match=r"first quarter turn fails.*not along"):
        plan_flip(paper_robot, load_item("cooked_scallop"), FlipOptions(strategy="regrasp"))
    with pytest.raises(InputError, match="regrasp"):
        plan_flip(paper_robot, load_item("salmon_sashimi"), FlipOptions(strategy="pivot"))
    slice_ = load_item("salmon_sashimi")
    with pytest.raises(PlanningError, match="misses") as above:
        flip_setup(paper_robot, slice_, FlipOptions(angle=1.5), line_height=0.006)
    assert above.value.limit == "grasp line"
    with pytest.raises(PlanningError, match="socks on it") as low:
        flip_setup(paper_robot, slice_, FlipOptions(angle=1.5), line_height=0.004)
    assert low.value.needed == pytest.approx(4.5e-3) and low.value.allowed == 0.004


def test_a_straight_free_move_keeps_the_tips_on_their_segment_and_the_arm_consistent(
    paper_robot, slice_flip
):
    """The approach moves each sock straight along its normal; the arm's stored acceleration
    is the second central difference of its positions (to the difference's O(dt^2) error,
    under 10 % of the peak at these 10 knots)."""
    plan = slice_flip
    at = plan.phases.index("squeeze")
    start = np.stack([s.joints[0] for s in plan.sticks])
    goal = np.stack([s.joints[at] for s in plan.sticks])
    target = plan.base_position[0] + [0.0, 0.01, 0.02]
    item = load_item("salmon_sashimi")
    move = free_motion(paper_robot, start, goal, plan, 0, item, straight=True, base_goal=target)
    for k in (0, 1):
        tips = move.sticks[k].tip - move.base_position  # the gripper does not turn
        a, b = tips[0], tips[-1]
        along = (tips - a) @ (b - a) / np.dot(b - a, b - a)
        off = tips - a - along[:, None] * (b - a)
        assert np.max(np.linalg.norm(off, axis=1)) < 1e-9
    np.testing.assert_allclose(move.base_position[-1], target, atol=1e-12)
    dt = np.diff(move.t)[0]
    central = move.base_position[2:] - 2 * move.base_position[1:-1] + move.base_position[:-2]
    peak = np.max(np.abs(move.base_acceleration))
    assert peak > 0.1
    np.testing.assert_allclose(move.base_acceleration[1:-1], central / dt**2, atol=0.1 * peak)
