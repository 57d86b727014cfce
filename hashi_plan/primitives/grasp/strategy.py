"""Grasp strategies: how the gripper takes the item, on the grasp's one problem.

A strategy sets the options that differ between ways of taking the same item from the same
scene; every one is then the grasp's problem, rows and re-check:

- ``"pinch"``: the open-air pinch, the gripper as the options tilt it (level by default): the
  socks' friction carries the weight.
- ``"cradle"``: the pinch with its grasp line below a round item's centre
  (:mod:`~hashi_plan.primitives.grasp.cradle`), as low as the support, the rods and the
  friction cone allow: the contacts' normals point up and carry part of the weight, so the
  squeeze is less (ellipsoids and spheres only).
- ``"angled"``: the pinch at the wrist tilt the planner chooses within the options'
  ``wrist_range`` (:mod:`~hashi_plan.primitives.grasp.angled`): the tilt whose plan squeezes
  least. It plans a dozen or so tilts, and ``"auto"`` does not try it: no tilt between the
  level pinch and the quarter turn changed an item's verdict in the sweep
  (``docs/strategies.md``).
- ``"orthogonal"``: the gripper a quarter turn about the horizontal axis across the grasp line,
  the line vertical, stick 0 under the item: its sock's normal carries the weight. The item
  must rest on a rack (:mod:`hashi_plan.rack`) for the lower stick to pass under it.
- ``"lift"``: the large-object lift under, from a rack: the quarter turn, the lower stick
  slid on under the item until its sock is past the far side, so the item rests on its shaft
  (:class:`~hashi_plan.primitives.core.shelf.Shelf`), the upper sock on top keeping it from
  rolling. The shaft's contact lies up the rod, its lever on the sensor shorter than a
  sock's by that distance.
- ``"auto"``: each of :data:`AUTO_ORDER` in turn; the first whose plan passes its re-check is
  the plan, else a :class:`~hashi_plan.errors.StrategyError` lists each one's refusal. The
  pinch comes first, the cradle next: neither needs a rack (the cradle refuses at once an
  item whose sides do not curve under it); the lift last, as it needs the most room under
  the item.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hashi_plan.errors import InputError, PlanningError, StrategyError
from hashi_plan.primitives.grasp.options import GraspOptions

STRATEGIES = ("auto", "pinch", "cradle", "angled", "orthogonal", "lift")
#: The order ``"auto"`` tries the strategies in.
AUTO_ORDER = ("pinch", "cradle", "orthogonal", "lift")
#: The strategies that turn the gripper a quarter turn over a rack.
QUARTER_TURNED = ("orthogonal", "lift")
#: The orthogonal grasp's wrist tilt [rad].
QUARTER_TURN = 0.5 * np.pi


def check_strategy(options: GraspOptions) -> None:
    """Refuse an unknown strategy, or a wrist tilt a strategy sets itself.

    Raises:
        InputError: naming the strategy and the valid ones, or the tilt.
    """
    if options.strategy not in STRATEGIES:
        raise InputError(f"unknown grasp strategy {options.strategy!r}; valid: {STRATEGIES}")
    tilts = (0.0, QUARTER_TURN) if options.strategy in (*QUARTER_TURNED, "auto") else (0.0,)
    if options.strategy != "pinch" and options.wrist_tilt not in tilts:
        raise InputError(
            f"strategy {options.strategy!r} chooses the wrist's tilt; it takes no wrist_tilt "
            f"(got {np.degrees(options.wrist_tilt):g} deg)"
        )
    if options.strategy != "angled" and options.wrist_range != QUARTER_TURN:
        raise InputError(
            f"wrist_range bounds the 'angled' strategy's search; strategy {options.strategy!r} "
            "takes none"
        )
    if options.line_height is not None and options.strategy not in ("pinch", "cradle"):
        raise InputError(
            f"strategy {options.strategy!r} places its own grasp line: it takes no line_height"
        )
    if options.shelf and options.strategy not in ("lift", "auto"):
        raise InputError(
            f"a shelf is the lift's: strategy {options.strategy!r} takes no shelf "
            "(use strategy='lift')"
        )


def strategy_options(options: GraspOptions, strategy: str) -> GraspOptions:
    """The options of one concrete strategy (``"pinch"``, ``"cradle"``, ``"orthogonal"`` or
    ``"lift"``; the cradle's line is then :func:`~hashi_plan.primitives.grasp.cradle.
    cradle_options`'s).

    Raises:
        PlanningError: the scene cannot take it (an orthogonal grasp or a lift without a
            rack), with ``limit="scene"``.
    """
    if strategy in QUARTER_TURNED:
        if options.rack is None:
            grasp = "an orthogonal grasp" if strategy == "orthogonal" else "a lift"
            raise PlanningError(
                f"{grasp} puts a stick under the item: it needs the item on a rack",
                limit="scene",
            )
        return dataclasses.replace(
            options, strategy=strategy, wrist_tilt=QUARTER_TURN, shelf=strategy == "lift"
        )
    if strategy == "cradle":
        if options.rack is not None:
            raise PlanningError(
                "a cradle holds the item from its sides over a flat support, not off a rack",
                limit="scene",
            )
        height = options.line_height if options.strategy == "cradle" else None
        return dataclasses.replace(
            options, strategy=strategy, wrist_tilt=0.0, shelf=False, line_height=height
        )
    tilt = 0.0 if options.strategy != "pinch" else options.wrist_tilt
    height = options.line_height if options.strategy == "pinch" else None
    return dataclasses.replace(
        options, strategy=strategy, wrist_tilt=tilt, shelf=False, line_height=height
    )


def refusal(item: str, refusals: dict[str, PlanningError]) -> StrategyError:
    """The error of an ``"auto"`` grasp every strategy refused: one line naming each one's
    binding limit, in the order tried."""
    parts = "; ".join(f"{name}: {err}" for name, err in refusals.items())
    return StrategyError(f"no strategy grasps {item} ({parts})", refusals)
