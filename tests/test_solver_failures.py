"""FATROP's failure paths: a solve cut short is a PlanningError with the solver's status and
how it ended, for every primitive, never an exception of another kind."""

from __future__ import annotations

import numpy as np
import pytest

from hashi_plan.errors import PlanningError
from hashi_plan.planner import Planner
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.roll.problem import RollOptions

CUT_SHORT = 2  # iterations: far fewer than any of these solves takes


@pytest.fixture(scope="module")
def planner(paper_robot):
    return Planner(paper_robot)


@pytest.mark.slow
@pytest.mark.parametrize(
    "kind",
    ["grasp", "roll", "flip"],
)
def test_a_fatrop_solve_cut_short_is_a_planning_error_that_says_so(planner, kind):
    if kind == "grasp":
        call = lambda: planner.grasp(  # noqa: E731
            "grape", GraspOptions(solver="fatrop", max_iterations=CUT_SHORT)
        )
    elif kind == "roll":
        options = RollOptions(solver="fatrop", max_iterations=CUT_SHORT)
        call = lambda: planner.roll("grape", np.radians(20.0), "y", options)  # noqa: E731
    else:
        options = FlipOptions(solver="fatrop", max_iterations=CUT_SHORT)
        call = lambda: planner.flip("sushi_roll", options)  # noqa: E731
    with pytest.raises(PlanningError) as info:
        call()
    err = info.value
    assert err.status is not None and "fatrop status" in str(err)
    assert "iterations, its limit" in str(err) and len(str(err).splitlines()) == 1
    # and the same request with room to finish plans
    assert (
        "fatrop"
        in {
            "grasp": lambda: planner.grasp("grape", GraspOptions(solver="fatrop")),
            "roll": lambda: planner.roll(
                "grape", np.radians(20.0), "y", RollOptions(solver="fatrop")
            ),
            "flip": lambda: planner.flip("sushi_roll", FlipOptions(solver="fatrop")),
        }[kind]().solver["name"]
    )
