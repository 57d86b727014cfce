"""The angled grasp: the planner chooses the wrist's tilt, within the arm's wrist range.

The tilt turns the gripper about the horizontal axis across the grasp line, the sticks and the
line together (:class:`~hashi_plan.primitives.grasp.options.GraspOptions`' ``wrist_tilt``):
stick 0 goes under, gravity loads the sticks more along their length, and the lower contact's
normal takes up part of the weight that friction carried.

The tilt is not a variable of the grasp's NLP, because the scene that NLP is built on moves
with it and not smoothly: where the tilted line meets the item, the approach along it, which
rows the support and a rack add, and the closed-form refusals (the lower sock meeting the
support, the contacts leaving the friction cone). So the choice is an outer, bounded scalar
minimisation over plans,

    tilt* = argmin_{0 <= tilt <= wrist_range} peak_squeeze(plan_grasp(tilt)),

each plan a pinch so tilted, solved on the persistent problem and re-checked; the objective is
the plan's peak normal force on the item [N] (what the food feels, and with the lever what
the sensors read), and a refused tilt counts as worse than any plan. The search is a grid
every :data:`TILT_STEP`, most of whose refused tilts cost only the closed-form checks, then
scipy's bounded Brent between the best grid tilt's neighbours, to :data:`TILT_TOLERANCE`; a
refined tilt replaces the grid's best only where it squeezes :data:`PEAK_TOLERANCE` less. The
peak need not be unimodal in the tilt (over a rack it falls toward the quarter turn after
rising), which is why the grid comes first.

``docs/strategies.md`` records the sweep behind it: on a flat support every item's least
squeeze rises with the tilt, so the search returns the level pinch; over a rack an interior
tilt beats the quarter turn by a few per cent (the sushi roll at about 70 degrees).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from hashi_plan.errors import PlanningError
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.grasp.options import GraspOptions

#: The grid's spacing over the wrist range [rad].
TILT_STEP = math.radians(10.0)
#: The refinement's tolerance on the tilt [rad].
TILT_TOLERANCE = math.radians(1.0)
#: How much less a refined tilt must squeeze than the best grid tilt to replace it [N]: the
#: plans' peaks move by about this between neighbouring tilts from the knots alone.
PEAK_TOLERANCE = 1e-3


@dataclass(frozen=True)
class TiltTrial:
    """One tilt the search planned.

    Attributes:
        tilt: the wrist tilt [rad].
        peak_squeeze: the plan's peak normal force on the item [N]; ``inf`` if refused.
        refusal: why the tilt was refused, or ``None`` if it planned.
    """

    tilt: float
    peak_squeeze: float
    refusal: PlanningError | None


@dataclass(frozen=True)
class TiltSearch:
    """The angled grasp's search: the tilt chosen, its plan, and every tilt tried.

    Attributes:
        tilt: the chosen wrist tilt [rad].
        plan: the plan at that tilt (re-checked, as every grasp).
        trials: each tilt planned, in the order tried.
    """

    tilt: float
    plan: Plan
    trials: tuple[TiltTrial, ...]


def grid_tilts(wrist_range: float) -> np.ndarray:
    """The search's grid over ``[0, wrist_range]`` [rad]: every :data:`TILT_STEP`, and the
    range's end."""
    count = max(1, math.ceil(wrist_range / TILT_STEP - 1e-9))
    return np.linspace(0.0, wrist_range, count + 1)


def tilted_pinch(options: GraspOptions, tilt: float) -> GraspOptions:
    """The angled strategy's candidate at ``tilt`` [rad]: the pinch so tilted, the other
    options as given (the wrist range the pinch's default, as it takes none)."""
    return dataclasses.replace(
        options, strategy="pinch", wrist_tilt=tilt, wrist_range=GraspOptions.wrist_range
    )


def search_tilt(
    plan_at: Callable[[float], Plan], wrist_range: float, what: str = "the item"
) -> TiltSearch:
    """The tilt within ``[0, wrist_range]`` whose plan squeezes least.

    Args:
        plan_at: plans the grasp at a given tilt [rad], raising
            :class:`~hashi_plan.errors.PlanningError` where it cannot.
        wrist_range: the largest tilt the arm's wrist gives [rad], in (0, pi/2].
        what: the item's name, for the refusal.

    Raises:
        PlanningError: no tilt plans; it names each grid tilt's limit, and takes the limit,
            need and allowance of the level pinch (the tilt 0).
    """
    tried: dict[float, TiltTrial] = {}
    least: dict[str, Plan] = {}  # the plan of the least peak so far

    def peak(tilt: float) -> float:
        if tilt not in tried:
            try:
                plan = plan_at(tilt)
            except PlanningError as err:
                tried[tilt] = TiltTrial(tilt, math.inf, err)
            else:
                tried[tilt] = TiltTrial(tilt, plan.peak_squeeze, None)
                if "plan" not in least or plan.peak_squeeze < least["plan"].peak_squeeze:
                    least["plan"] = plan
        return tried[tilt].peak_squeeze

    grid = grid_tilts(wrist_range)
    peaks = [peak(float(tilt)) for tilt in grid]
    best = int(np.argmin(peaks))
    if not math.isfinite(peaks[best]):
        raise _refusal(what, wrist_range, list(tried.values()))
    grid_best = least["plan"]
    # Brent's parabolas need finite values: a refused tilt counts as twice the best peak
    worse = 2.0 * peaks[best]
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    if high > low:
        minimize_scalar(
            lambda tilt: min(peak(float(tilt)), worse),
            bounds=(float(low), float(high)),
            method="bounded",
            options={"xatol": TILT_TOLERANCE},
        )
    chosen = min(tried.values(), key=lambda trial: trial.peak_squeeze)
    if chosen.peak_squeeze > peaks[best] - PEAK_TOLERANCE:  # no real gain: the round tilt
        return TiltSearch(float(grid[best]), grid_best, tuple(tried.values()))
    return TiltSearch(chosen.tilt, least["plan"], tuple(tried.values()))


def _refusal(what: str, wrist_range: float, trials: list[TiltTrial]) -> PlanningError:
    """Every tilt refused: one line with each one's limit; the level pinch's figures (the
    first tilt's, as a refused ``"auto"`` takes its first strategy's)."""
    limits = ", ".join(
        f"{math.degrees(trial.tilt):.0f} deg: {trial.refusal.limit or 'solver'}"
        for trial in trials
        if trial.refusal is not None
    )
    level = trials[0].refusal
    assert level is not None  # every tilt tried was refused; internal invariant, not input
    return PlanningError(
        f"no wrist tilt within 0-{math.degrees(wrist_range):.0f} deg grasps {what} ({limits}); "
        f"level: {level}",
        limit=level.limit,
        needed=level.needed,
        allowed=level.allowed,
    )
