"""Can a pinch hold this item here? The grasp's necessary conditions, answered without the
trajectory NLP (a first increment of the feasibility query for higher-level planners).

For one candidate (an item and the grasp's options: item yaw, grasp line yaw, support height,
protocol) it places the scene, and refuses it, naming the limit, when:

1. the grasp line misses the item or puts the socks on the support (the scene);
2. a squeeze along the grasp line leaves a friction cone
   (:func:`~hashi_plan.primitives.grasp.budget.check_line_in_cones`), or, where the normals
   are not both horizontal, no forces in the cones hold the item still against its weight
   (:func:`~hashi_plan.primitives.grasp.hold.holds_still`, a small linear program);
3. a tip cannot reach its open, approach or touching point (the closed-form IK: reach,
   platform travel, linkage geometry, servo range);
4. the squeeze friction needs over the lifted knots (at least ``min_squeeze``) exceeds what
   the damage force or the sensors' limits allow at the touching pose
   (:func:`~hashi_plan.primitives.grasp.budget.squeeze_budget`);
5. a shaft would cut the item when its tip touches (the grasp's shaft rows with no force yet).

They are checked in ``plan_grasp``'s order (its closed-form refusals first), so a refusal both
make names the same limit.

Each is a necessary condition of the planner's problem, so a refusal here is one the planner
would make too (``tests/test_feasibility.py`` checks it on a sweep). The converse is not
guaranteed: the trajectory's own limits (servo speeds and torques, the shafts once the
squeeze bends the rods) are not modelled; ``benchmarks/bench_feasibility.py`` lists the
candidates where the two disagree.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hashi_plan.errors import (
    LimitError,
    LinkageGeometryError,
    PlanningError,
    ReachError,
    ServoLimitError,
    TravelLimitError,
)
from hashi_plan.items import Item
from hashi_plan.primitives.core.scene import Scene
from hashi_plan.primitives.grasp.angled import grid_tilts, tilted_pinch
from hashi_plan.primitives.grasp.budget import (
    check_holds_still,
    check_line_in_cones,
    cone_refusal,
    squeeze_budget,
)
from hashi_plan.primitives.grasp.cradle import cradle_options
from hashi_plan.primitives.grasp.options import GraspOptions, check_grasp_options
from hashi_plan.primitives.grasp.problem import build_scene
from hashi_plan.primitives.grasp.shafts import shaft_margin
from hashi_plan.primitives.grasp.strategy import AUTO_ORDER, check_strategy, strategy_options
from hashi_plan.robot.model import Robot

#: The limit a kinematic refusal names, by the error the closed-form IK raises.
KINEMATIC_LIMITS = (
    (ReachError, "stick reach"),
    (TravelLimitError, "platform travel"),
    (LinkageGeometryError, "linkage geometry"),
    (ServoLimitError, "servo range"),
)


@dataclass(frozen=True)
class Feasibility:
    """The verdict on one grasp candidate.

    Attributes:
        feasible: no necessary condition is violated.
        limit: the binding limit when refused (``"grasp line"``, ``"support clearance"``,
            ``"stick reach"``, ``"platform travel"``, ``"linkage geometry"``, ``"servo
            range"``, ``"shaft clearance"``, ``"friction cone"``, ``"damage force"``,
            ``"sensor force"``, ``"sensor torque"``), else ``None``.
        least_squeeze: the larger normal force the grasp needs at a contact [N] (``nan``
            when it was refused before the forces).
        allowed_squeeze: the squeeze the tightest force limit allows [N] (``nan`` likewise).
        reason: one line saying why.
    """

    feasible: bool
    limit: str | None
    least_squeeze: float
    allowed_squeeze: float
    reason: str


def grasp_feasibility(robot: Robot, item: Item, options: GraspOptions | None = None) -> Feasibility:
    """Whether a grasp of ``item`` with ``options`` meets the grasp's necessary conditions, by
    its strategy (``"auto"``: the first of them that does, else the pinch's refusal).

    Raises:
        InputError: invalid options (as :func:`~hashi_plan.primitives.grasp.solve.plan_grasp`).
    """
    options = options or GraspOptions()
    check_grasp_options(options)
    check_strategy(options)
    if options.strategy == "auto":  # as plan_grasp: feasible if one of them is
        verdicts = []
        for name in AUTO_ORDER:
            verdict = grasp_feasibility(robot, item, dataclasses.replace(options, strategy=name))
            if verdict.feasible:
                return verdict
            verdicts.append(verdict)
        return verdicts[0]
    if options.strategy == "angled":  # feasible if a tilt of the search's grid is
        return _angled_feasibility(robot, item, options)
    try:
        options = strategy_options(options, options.strategy)
        options = cradle_options(robot, item, options)
    except PlanningError as err:
        return _refused(err.limit or "scene", str(err))
    try:
        scene = build_scene(robot, item, options)
    except PlanningError as err:
        return _refused(err.limit or "grasp line", str(err))
    # in plan_grasp's order, so that a refusal both make names the same limit
    try:
        check_line_in_cones(scene, options)
    except PlanningError as err:
        return _refused("friction cone", str(err))
    try:
        check_holds_still(scene, options)
    except PlanningError as err:
        return _refused("friction cone", str(err))
    for stick, contact in enumerate(scene.contacts):
        for where, point in (
            ("open", contact.open),
            ("approach", contact.pre),
            ("touch", contact.touch),
        ):
            try:
                robot.sticks[stick].ik(robot.tip_in_mount(stick, point))
            except LimitError as err:
                kinds = (name for kind, name in KINEMATIC_LIMITS if isinstance(err, kind))
                limit = next(kinds, "joint range")
                return _refused(limit, f"stick {stick} at its {where} point: {err}")
    # the contact nearest its limit, as plan_grasp refuses by it
    budget = squeeze_budget(robot, scene, options)
    if not np.isfinite(budget.needed):
        return _refused("friction cone", str(cone_refusal(scene, options, budget.when)))
    _, limit, needed, allowed = budget.shortfall
    needed = max(needed, options.min_squeeze)
    if needed > allowed:
        return Feasibility(
            False,
            limit,
            needed,
            allowed,
            f"{item.name} needs {needed:.3g} N squeeze; the {limit} limit allows {allowed:.3g} N",
        )
    shafts = _shaft_refusal(robot, scene)
    if shafts is not None:
        return Feasibility(False, "shaft clearance", needed, allowed, shafts)
    return Feasibility(True, None, needed, allowed, f"{needed:.3g} N of {allowed:.3g} N allowed")


def _angled_feasibility(robot: Robot, item: Item, options: GraspOptions) -> Feasibility:
    """The ``"angled"`` strategy's verdict: the pinch's at each tilt of the search's grid
    (:func:`~hashi_plan.primitives.grasp.angled.grid_tilts`); the feasible one needing the
    least squeeze, else the level pinch's refusal (as the planner's search names it)."""
    verdicts = [
        grasp_feasibility(robot, item, tilted_pinch(options, float(tilt)))
        for tilt in grid_tilts(options.wrist_range)
    ]
    feasible = [v for v in verdicts if v.feasible]
    if feasible:
        return min(feasible, key=lambda v: v.least_squeeze)

    return verdicts[0]


def _shaft_refusal(robot: Robot, scene: Scene) -> str | None:
    """Why a shaft would cut the item at the touching pose, or ``None``
    (:func:`~hashi_plan.primitives.grasp.shafts.shaft_margin`: the grasp's shaft rows with no
    force yet, no dent and no bending, where every grasp passes)."""
    least = shaft_margin(robot, scene)
    if least.margin >= 0.0:
        return None
    return (
        f"stick {least.stick}'s shaft, {least.height * 1e3:.1f} mm above its tip, would cut "
        f"the {scene.item.name} by {-least.margin * 1e3:.2f} mm when it touches"
    )


def _refused(limit: str, reason: str) -> Feasibility:
    return Feasibility(False, limit, math.nan, math.nan, reason)
