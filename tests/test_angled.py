"""The angled grasp: the planner's choice of the wrist's tilt.

Truths: curves whose least is known (the search against them, refused stretches and a second,
higher valley included), the level pinch and the orthogonal grasp planned on their own (the
search has both among its candidates, so its plan squeezes no more than either), the plan's
re-check from its file, and MuJoCo holding the chosen plan.
"""

from __future__ import annotations

import math
import subprocess
from types import SimpleNamespace

import numpy as np
import pytest

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import load_item
from hashi_plan.plan.check import check_plan
from hashi_plan.plan.schema import load_plan
from hashi_plan.planner import Planner
from hashi_plan.primitives.grasp.angled import (
    PEAK_TOLERANCE,
    TILT_STEP,
    TILT_TOLERANCE,
    grid_tilts,
    search_tilt,
)
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.rack import Rack
from hashi_plan.verify import verify_plan

RACK = Rack(slot=0.02, height=0.025)


def _curve(peak, refused=lambda tilt: False, limit="support clearance"):
    """A stand-in planner: a plan whose peak squeeze is ``peak(tilt)``, refused where
    ``refused(tilt)`` (need over allowance growing with the tilt)."""

    def plan_at(tilt: float):
        if refused(tilt):
            raise PlanningError("refused", limit=limit, needed=1.0 + tilt, allowed=1.0)
        return SimpleNamespace(peak_squeeze=peak(tilt), tilt=tilt)

    return plan_at


@pytest.mark.parametrize("degrees", [5.0, 25.0, 90.0])
def test_the_grid_spans_the_range_no_coarser_than_its_step(degrees):
    grid = grid_tilts(math.radians(degrees))
    assert grid[0] == 0.0 and grid[-1] == pytest.approx(math.radians(degrees), abs=1e-15)
    assert np.all(np.diff(grid) <= TILT_STEP + 1e-12) and np.all(np.diff(grid) > 0)


def test_the_search_finds_a_valley_between_grid_tilts_past_a_refused_stretch():
    best = math.radians(63.7)
    search = search_tilt(
        _curve(
            lambda t: 0.4 + (t - best) ** 2,
            refused=lambda t: math.radians(15) < t < math.radians(35),
        ),
        0.5 * math.pi,
    )
    assert abs(search.tilt - best) <= TILT_TOLERANCE
    assert search.plan.tilt == search.tilt  # the plan returned is the chosen tilt's
    tried = {trial.tilt for trial in search.trials}
    assert {float(t) for t in grid_tilts(0.5 * math.pi)} <= tried
    refused = [trial for trial in search.trials if trial.refusal is not None]
    assert refused and all(math.isinf(trial.peak_squeeze) for trial in refused)


def test_the_search_takes_the_deeper_of_two_valleys():
    """Over a rack the peak rises from the level pinch and falls again toward the quarter
    turn: a local search from the level would stop in the first valley."""
    low, deep = math.radians(8.0), math.radians(74.0)

    def peak(t):
        return min(0.45 + 4 * (t - low) ** 2, 0.38 + 4 * (t - deep) ** 2)

    search = search_tilt(_curve(peak), 0.5 * math.pi)
    assert abs(search.tilt - deep) <= TILT_TOLERANCE
    assert search.plan.peak_squeeze == pytest.approx(0.38, abs=4 * TILT_TOLERANCE**2)


def test_a_refined_tilt_must_gain_a_millinewton_over_the_grid():
    """A valley 4 degrees past the grid tilt 60, found 0.7 mN below it: the grid tilt stays;
    made 2 mN deeper, the refined tilt wins."""
    best = math.radians(64.0)
    for depth, wins in ((0.5e-3, False), (2e-3, True)):

        def peak(t, depth=depth):
            valley = max(0.0, 1.0 - ((t - best) / math.radians(4.0)) ** 2)
            return 0.4 + 0.05 * (t - best) ** 2 - depth * valley

        search = search_tilt(_curve(peak), 0.5 * math.pi)
        if wins:
            assert abs(search.tilt - best) <= TILT_TOLERANCE
        else:
            assert search.tilt == pytest.approx(math.radians(60.0))
            assert search.plan.peak_squeeze == peak(math.radians(60.0))
            assert peak(math.radians(60.0)) - min(t.peak_squeeze for t in search.trials) < (
                PEAK_TOLERANCE
            )


def test_a_search_every_tilt_refuses_names_the_level_pinchs_limit():
    plan_at = _curve(lambda t: 0.0, refused=lambda t: True, limit="sensor torque")
    with pytest.raises(PlanningError) as err:
        search_tilt(plan_at, math.radians(30), "a test item")
    assert err.value.limit == "sensor torque"
    assert err.value.needed == pytest.approx(1.0)  # the level pinch's (the tilt 0)
    assert "0-30 deg grasps a test item" in str(err.value) and "30 deg: sensor torque" in str(
        err.value
    )


def test_the_angled_grasp_squeezes_no_more_than_the_level_pinch(paper_robot):
    planner = Planner(paper_robot)
    grape = load_item("grape")
    pinch = planner.grasp(grape, GraspOptions())
    angled = planner.grasp(grape, GraspOptions(strategy="angled", wrist_range=math.radians(10)))
    assert angled.peak_squeeze <= pinch.peak_squeeze + 1e-6
    assert angled.options["strategy"] == "angled"
    assert angled.options["wrist_range"] == pytest.approx(math.radians(10))
    assert 0.0 <= angled.options["wrist_tilt"] <= math.radians(10)
    assert check_plan(angled) == []


def test_a_tilted_line_no_cone_holds_is_refused_before_the_solve(paper_robot):
    """The grape at 30 degrees: the feasibility query's linear programme refuses it, and so
    does the planner, naming the same limit, where it used to run the solver to failure."""
    planner = Planner(paper_robot)
    options = GraspOptions(wrist_tilt=math.radians(30))
    verdict = planner.feasible("grape", options)
    assert not verdict.feasible and verdict.limit == "friction cone"
    with pytest.raises(PlanningError) as err:
        planner.grasp("grape", options)
    assert err.value.limit == "friction cone"


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (GraspOptions(strategy="angled", wrist_range=0.0), "wrist_range must lie in (0, 90] deg"),
        (GraspOptions(strategy="angled", wrist_range=2.0), "wrist_range must lie in (0, 90] deg"),
        (GraspOptions(wrist_range=0.3), "strategy 'pinch' takes none"),
        (GraspOptions(strategy="angled", wrist_tilt=0.2), "it takes no wrist_tilt"),
        (GraspOptions(strategy="angled", wrist_tilt=0.5 * math.pi), "it takes no wrist_tilt"),
    ],
)
def test_angled_options_are_refused_before_any_work(paper_robot, options, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Planner(paper_robot).grasp("grape", options)


def test_the_cli_plans_an_angled_grasp_and_refuses_a_bad_range(tmp_path):
    out = tmp_path / "angled.json"
    run = subprocess.run(
        ["hashi-plan", "plan", "grasp", "--item", "grape", "--strategy", "angled",
         "--wrist-range", "5", "-o", str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "planned grasp (angled, wrist tilt" in run.stdout
    assert load_plan(out).options["strategy"] == "angled"
    bad = tmp_path / "bad.json"
    run = subprocess.run(
        ["hashi-plan", "plan", "grasp", "--item", "grape", "--strategy", "angled",
         "--wrist-range", "120", "-o", str(bad)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert run.returncode == 2
    assert "wrist_range must lie in (0, 90] deg, got 120 deg" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and not bad.exists()


@pytest.mark.slow
def test_over_a_rack_the_chosen_tilt_beats_the_quarter_turn_and_holds(paper_robot, tmp_path):
    planner = Planner(paper_robot)
    sushi = load_item("sushi_roll")
    orthogonal = planner.grasp(sushi, GraspOptions(strategy="orthogonal", rack=RACK))
    angled = planner.grasp(sushi, GraspOptions(strategy="angled", rack=RACK))
    assert angled.peak_squeeze < orthogonal.peak_squeeze
    assert 0.0 < angled.options["wrist_tilt"] < 0.5 * math.pi
    reread = load_plan(angled.save(tmp_path / "angled.json"))
    assert check_plan(reread) == []
    assert verify_plan(paper_robot, reread).passed
