"""``plan_roll``: solve the roll problem after a grasp, and return grasp and roll as one plan.

The plan's first phases are the grasp's (approach, close, squeeze, lift); the ``roll`` phase
follows, so the plan verifies in MuJoCo from the item resting on the support like any grasp.
A request beyond one stroke is refused with the stroke the workspace allows, found by solving
the same problem for the largest turn.
"""

from __future__ import annotations

import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.interrupt import interruptible
from hashi_plan.primitives.core.recheck import recheck
from hashi_plan.primitives.core.sequence import concatenate
from hashi_plan.primitives.core.setup import built_problems
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.primitives.roll.problem import (
    RollOptions,
    build_roll,
    check_roll_options,
    check_roll_request,
    largest_stroke,
)
from hashi_plan.primitives.roll.stroke import (
    assemble_roll,
    solve_roll_problem,
    solve_stroke,
)
from hashi_plan.primitives.roll.strokes import plan_strokes, set_down
from hashi_plan.robot.model import Robot


@interruptible()  # Ctrl-C anywhere in it stops it, even inside CasADi
def plan_roll(
    robot: Robot,
    item: Item,
    angle: float,
    axis: str,
    *,
    grasp: Plan | None = None,
    options: RollOptions | None = None,
) -> Plan:
    """Grasp ``item`` (or take ``grasp``) and roll it by ``angle`` [rad] about ``axis``
    (``"y"`` or ``"z"`` of the gripper frame); see :mod:`hashi_plan.primitives.roll.problem`.

    Raises:
        InputError: a bad angle, axis or option.
        PlanningError: the item cannot roll so (its shape), the grasp fails, or the turn is
            beyond one stroke (the message states the reachable angle).
    """
    options = options or RollOptions()
    check_roll_request(angle, axis, options)
    check_roll_options(options)  # before the grasp is planned
    if grasp is None:
        grasp = plan_grasp(robot, item, options.grasp)
    cap = largest_stroke(options)
    kept = built_problems(robot)  # the strokes' built problems, shared with its grasps
    try:
        if abs(angle) > cap:
            raise PlanningError(
                f"the item would turn at up to {15 / 8 * abs(angle) / options.duration:.2f} "
                f"rad/s, above max_turn_rate {options.max_turn_rate:g} rad/s",
                limit="turn rate",
            )
        problem = build_roll(
            robot, item, grasp, angle, axis, options, put_down=options.put_down, templates=kept
        )
        values, info = solve_stroke(problem, options)
    except PlanningError as err:
        tried = []
        if axis == "z":
            fewest = max(2, int(np.ceil(abs(angle) / cap)))
            for count in range(fewest, options.max_strokes + 1):  # the fewest that work
                try:
                    probe = build_roll(
                        robot,
                        item,
                        grasp,
                        angle / count,
                        axis,
                        options,
                        put_down=True,
                        templates=kept,
                    )
                    first = (probe, *solve_stroke(probe, options))  # stroke 1, solved: reused
                    return plan_strokes(robot, item, angle, count, grasp, options, first)
                except PlanningError as failed:
                    tried.append(f"{count} strokes: {failed}")
        beyond = np.sign(angle) * min(abs(angle), cap)
        reach = reachable_angle(robot, item, grasp, axis, beyond, options)
        raise PlanningError(
            f"a roll of {np.degrees(angle):.1f} deg about the gripper's {axis} axis is beyond "
            f"one stroke for {item.name}: the workspace and limits allow "
            f"{np.degrees(reach):.1f} deg ({err})"
            + (
                "; with regrasps on the support, " + "; ".join(tried)
                if axis == "z"
                else "; several strokes need the z axis (a regrasp on the support)"
            ),
            limit="stroke",
            needed=abs(angle),
            allowed=abs(reach),
            status=err.status,
        ) from err
    plan = assemble_roll(robot, grasp, problem, values, info, options)
    if options.put_down:
        placed = set_down(robot, item, options.grasp, plan)
        plan = concatenate([plan, placed], "roll", records=plan)  # the roll's limits and record
    return recheck(plan, info["status"])


def roll_request(
    robot: Robot,
    item: Item,
    options: RollOptions | None,
    *,
    angle: float,
    axis: str,
    grasp: Plan | None = None,
) -> Plan:
    """:func:`plan_roll` in the registry's shape, ``(robot, item, options, **request)``
    (:data:`~hashi_plan.primitives.registry.PRIMITIVES`)."""
    return plan_roll(robot, item, angle, axis, grasp=grasp, options=options)


#: Most IPOPT iterations of one probe of :func:`reachable_angle` (``RollOptions``' default
#: limit; with 120, probes near the grape's 74-77 degree reach about z failed, and it was
#: stated as 59).
PROBE_ITERATIONS = 300


def reachable_angle(
    robot: Robot,
    item: Item,
    grasp: Plan,
    axis: str,
    beyond: float,
    options: RollOptions | None = None,
    resolution: float = np.radians(1.0),
) -> float:
    """The largest turn [rad] one stroke reaches about ``axis``, toward ``beyond`` (a turn
    known to be out of reach), by bisection on the solved problem, to ``resolution``; 0 if not
    even ``resolution`` is.

    Each probe is one solve with ``options.solver`` of at most :data:`PROBE_ITERATIONS`,
    IPOPT's with no unscaled retry (a turn out of reach costs IPOPT hundreds of iterations to
    call infeasible, twice with the retry): a probe that does not converge counts as out of
    reach, so the turn returned is one the planner reaches, perhaps a little short of what
    the limits allow (the grape about z, under IPOPT's monotone barrier update: 74 degrees,
    77 with the retries at twice the time; under the adaptive one, :data:`ROLL_IPOPT`: 77,
    and 75 from the grasp IPOPT's adaptive update plans)."""
    options = options or RollOptions()
    low, high = 0.0, abs(beyond)
    sign = np.sign(beyond)
    kept = built_problems(robot)  # one problem for every probe, its turn a parameter
    iterations = min(PROBE_ITERATIONS, options.max_iterations)
    while high - low > resolution:
        middle = 0.5 * (low + high)
        probe = build_roll(robot, item, grasp, sign * middle, axis, options, templates=kept)
        try:
            solve_roll_problem(probe, options, iterations, retry=False)
            low = middle
        except PlanningError:
            high = middle
    return float(sign * low)
