"""The grasp feasibility query: its refusals are the planner's, and its numbers are the
closed-form refusals' own."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hashi_plan
from hashi_plan.errors import LimitError, PlanningError
from hashi_plan.items import load_item
from hashi_plan.primitives.core.scene import default_item_yaw
from hashi_plan.primitives.grasp.problem import GraspOptions, build_scene
from hashi_plan.primitives.grasp.solve import plan_grasp


@pytest.fixture(scope="module")
def planner(paper_robot):
    return hashi_plan.Planner(paper_robot)


@pytest.mark.slow
def test_every_refusal_of_the_query_is_one_the_planner_makes(planner):
    """Soundness and agreement on a seeded sweep (items x yaws x grasp lines): each
    condition is a necessary one of the planner's problem, so no candidate the query refuses
    plans; it names the limit the planner names where the planner refuses in closed form
    too; and the two verdicts agree on at least 99 % of the candidates, every disagreement
    printed with the planner's reason (``benchmarks/bench_feasibility.py`` runs a larger
    grid)."""
    rng = np.random.default_rng(11)
    names = ["grape", "raw_scallop", "tuna_nigiri", "sushi_roll", "potsticker", "edamame"]
    names += ["salmon_sashimi", "shrimp_small"]
    refused_by_both, disagreements, total = 0, [], 0
    for name in names:
        item = load_item(name)
        for _ in range(3):
            options = GraspOptions(
                item_yaw=default_item_yaw(item) + rng.uniform(0.0, np.pi / 2),
                grasp_yaw=rng.uniform(-0.4, 0.4),
            )
            verdict = planner.feasible(item, options)
            try:
                planner.grasp(item, options)
                planned, why, reason = True, "", ""
            except PlanningError as err:
                planned, why, reason = False, err.limit, str(err)
            total += 1
            assert verdict.feasible or not planned, (name, options, verdict)
            if not verdict.feasible:
                refused_by_both += 1
                if why in ("sensor torque", "sensor force", "damage force", "friction cone"):
                    assert verdict.limit == why
            elif not planned:
                yaw, line = np.degrees(options.item_yaw), np.degrees(options.grasp_yaw)
                disagreements.append(f"{name} yaw {yaw:.1f} line {line:.1f}: {reason}")
    assert refused_by_both >= 3  # the sweep does test refusals
    agreement = 1.0 - len(disagreements) / total
    print(f"agreement {agreement:.1%} of {total}; feasible by the query, refused by the planner:")
    for line in disagreements:
        print(f"  {line}")
    assert agreement >= 0.99, disagreements


def test_the_squeeze_it_reports_is_the_closed_form_refusal_s(planner, paper_robot):
    """The raw scallop: the query's least and allowed squeeze are the numbers plan_grasp's
    refusal states (0.759 N needed, the sensor torque's 0.63 N)."""
    verdict = planner.feasible("raw_scallop")
    with pytest.raises(PlanningError) as refusal:
        plan_grasp(paper_robot, load_item("raw_scallop"))
    assert not verdict.feasible and verdict.limit == refusal.value.limit == "sensor torque"
    assert verdict.least_squeeze == pytest.approx(refusal.value.needed, rel=1e-12)
    assert verdict.allowed_squeeze == pytest.approx(refusal.value.allowed, rel=1e-12)


def test_a_feasible_grasp_needs_at_least_the_least_squeeze_option(planner):
    """The grape's friction needs less than ``min_squeeze``: that floor is what it needs."""
    low = planner.feasible("grape", GraspOptions(min_squeeze=0.05))
    high = planner.feasible("grape", GraspOptions(min_squeeze=0.4))
    assert low.feasible and high.feasible and low.least_squeeze < 0.4
    assert high.least_squeeze == 0.4 and high.allowed_squeeze == low.allowed_squeeze


def test_an_unreachable_start_or_a_missing_grasp_line_names_its_limit(planner, paper_robot):
    """Starting 80 mm back from the touch tilts a stick past its servo range (the closed-form
    IK's refusal, and the planner's: it does not plan); a grasp line raised above the grape
    misses it."""
    far = planner.feasible("grape", GraspOptions(open_distance=0.08))
    assert not far.feasible and far.limit == "servo range" and "open point" in far.reason
    assert math.isnan(far.least_squeeze)
    with pytest.raises(LimitError):
        paper_robot.sticks[0].ik(
            paper_robot.tip_in_mount(0, build_scene(paper_robot, load_item("grape"),
                                                    GraspOptions(open_distance=0.08)).contacts[0].open)
        )  # fmt: skip
    with pytest.raises(PlanningError):
        planner.grasp("grape", GraspOptions(open_distance=0.08))
    high = planner.feasible("grape", GraspOptions(support_clearance=0.03))
    assert not high.feasible and high.limit == "grasp line"


@pytest.mark.slow
def test_an_item_no_forces_hold_still_is_one_the_planner_cannot_grasp(planner):
    """The linear program of the tilted normals (an item grasped above its equator, as the
    flat edamame is): every pose it refuses, the planner refuses too; and it refuses some."""
    item = load_item("edamame")
    refused = 0
    for yaw in np.radians([0.0, 30.0, 45.0, 60.0, 90.0]):
        for line in np.radians([0.0, 20.0]):
            options = GraspOptions(item_yaw=default_item_yaw(item) + yaw, grasp_yaw=line)
            verdict = planner.feasible(item, options)
            if verdict.feasible or "hold the edamame still" not in verdict.reason:
                continue
            refused += 1
            with pytest.raises(PlanningError):
                planner.grasp(item, options)
    assert refused >= 2
