"""Solve the grasp problem and turn the solution into a :class:`~hashi_plan.plan.Plan`.

``plan_grasp`` is the thin wrapper a user calls. Before solving it checks three necessary
conditions that decide most infeasible grasps in closed form or by a small linear programme:
that a squeeze along a level grasp line lies in the friction cones, that forces in the cones
hold the item at rest on a tilted one, and the squeeze friction needs against the squeeze the
sensor torque, sensor force and damage limits allow. After solving it re-checks the plan with
:func:`hashi_plan.plan.check.check_plan`; a plan that violates a limit is never returned.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.diagnosis import binding_limit
from hashi_plan.primitives.core.interrupt import interruptible
from hashi_plan.primitives.core.nlp import iteration_limit
from hashi_plan.primitives.core.recheck import recheck
from hashi_plan.primitives.core.scene import Scene
from hashi_plan.primitives.core.setup import built_problems
from hashi_plan.primitives.core.stick_model import tree_coordinates
from hashi_plan.primitives.grasp.angled import TiltSearch, search_tilt, tilted_pinch
from hashi_plan.primitives.grasp.assemble import assemble_plan
from hashi_plan.primitives.grasp.budget import (
    check_holds_still,
    check_line_in_cones,
    check_squeeze_budget,
    line_tilts,
)
from hashi_plan.primitives.grasp.cradle import cradle_options
from hashi_plan.primitives.grasp.knot import FORCE, NX, STICK, SUPPORT, TORSION
from hashi_plan.primitives.grasp.options import GraspOptions, check_grasp_options
from hashi_plan.primitives.grasp.problem import GraspProblem, build_grasp, build_scene
from hashi_plan.primitives.grasp.solvers import cold_attempts, solver_options, warm_solver_options
from hashi_plan.primitives.grasp.strategy import (
    AUTO_ORDER,
    check_strategy,
    refusal,
    strategy_options,
)
from hashi_plan.primitives.grasp.template import SLACK_FAMILIES
from hashi_plan.robot.limits import sensor_limits, usable_limits
from hashi_plan.robot.model import Robot


@interruptible()  # Ctrl-C anywhere in it stops it, even inside CasADi
def plan_grasp(
    robot: Robot,
    item: Item,
    options: GraspOptions | None = None,
    *,
    warm_start: Plan | None = None,
    scene: Scene | None = None,
    end_load: tuple[float, float] | None = None,
) -> Plan:
    """Plan a force-limited grasp, lift and (optionally) transport of ``item``.

    ``scene`` and ``end_load`` are :func:`~hashi_plan.primitives.grasp.problem.build_grasp`'s: a
    grasp in a given scene, ending on a given load (a put-down after a roll stroke). The problem is
    built once per structure for ``robot`` and kept
    (:func:`~hashi_plan.primitives.core.setup.built_problems`): the same as
    :meth:`hashi_plan.planner.Planner.grasp`.

    Raises:
        PlanningError: no grasp satisfies the limits (the message names the binding limit and
            by how much), or the solver failed (with its status).
    """
    options = options or GraspOptions()
    check_grasp_options(options)
    check_strategy(options)
    if options.strategy == "auto":
        refusals = {}
        for name in AUTO_ORDER:  # the first strategy that plans, re-checked
            try:
                concrete = strategy_options(options, name)
                return plan_grasp(robot, item, concrete, warm_start=warm_start, scene=scene)
            except PlanningError as err:
                refusals[name] = err
        raise refusal(item.name, refusals)
    if options.strategy == "angled":
        if scene is not None:
            raise InputError("an angled grasp builds its scene at each tilt: it takes no scene")
        return angled_search(robot, item, options, warm_start=warm_start).plan
    options = strategy_options(options, options.strategy)
    options = cradle_options(robot, item, options)
    if scene is None:
        scene = build_scene(robot, item, options)
    # the closed-form refusals need the scene only, not the NLP
    check_line_in_cones(scene, options)
    check_holds_still(scene, options)
    check_squeeze_budget(robot, scene, options)
    templates = built_problems(robot)
    problem = build_grasp(robot, item, options, scene=scene, end_load=end_load, templates=templates)
    return solve_grasp(robot, problem, warm_start=warm_start, templates=templates)


def angled_search(
    robot: Robot, item: Item, options: GraspOptions, *, warm_start: Plan | None = None
) -> TiltSearch:
    """The ``"angled"`` strategy's search: the pinch planned at the tilts
    :func:`~hashi_plan.primitives.grasp.angled.search_tilt` tries within
    ``options.wrist_range``; its plan records the strategy ``"angled"``, the tilt chosen as
    ``wrist_tilt``, and the range.

    Raises:
        PlanningError: no tilt in the range plans (each grid tilt's limit named).
    """

    def plan_at(tilt: float) -> Plan:
        return plan_grasp(robot, item, tilted_pinch(options, tilt), warm_start=warm_start)

    search = search_tilt(plan_at, options.wrist_range, item.name)
    recorded = {**search.plan.options, "strategy": "angled", "wrist_range": options.wrist_range}
    return replace(search, plan=replace(search.plan, options=recorded))


def plan_lift(
    robot: Robot, item: Item, options: GraspOptions | None = None, **request: Any
) -> Plan:
    """The large-object lift under (:mod:`~hashi_plan.primitives.grasp.strategy`'s
    ``"lift"``): :func:`plan_grasp` of ``item`` resting on ``options.rack``, the lower stick's
    shaft under it.

    Raises:
        InputError: ``options`` name another strategy.
        PlanningError: as :func:`plan_grasp` (``limit="scene"`` without a rack).
    """
    options = options or GraspOptions()
    if options.strategy not in ("pinch", "lift"):  # "pinch": GraspOptions' default
        raise InputError(f"a lift is the 'lift' strategy; options name {options.strategy!r}")
    return plan_grasp(robot, item, replace(options, strategy="lift"), **request)


def solve_grasp(
    robot: Robot,
    problem: GraspProblem,
    *,
    warm_start: Plan | None = None,
    templates: dict | None = None,
) -> Plan:
    """Solve a built grasp problem and assemble the plan.

    Args:
        robot: the robot the problem was built for.
        problem: from :func:`~hashi_plan.primitives.grasp.problem.build_grasp`.
        warm_start: a previous plan with the same knots. When it carries the NLP vectors of a
            problem of the same size (a plan of this planner does), they seed the solver's
            primal and dual values (:func:`warm_solver_options`), and should that solve fail,
            the problem is solved cold; otherwise its trajectories seed the states.
        templates: built problems to take a failed grasp's elastic diagnosis from and keep
            it in (:func:`~hashi_plan.primitives.grasp.problem.build_grasp`'s).

    Raises:
        PlanningError: the solver failed or returned a plan that violates a limit.
    """
    attempts = cold_attempts(problem.options)
    seed, duals = problem.x0, None
    if warm_start is not None:
        seed, duals = _seed(robot, problem, warm_start)
        if duals is not None:
            attempts.insert(0, ("solution", warm_solver_options(problem.options)))
        else:  # the previous plan's states stand in for the guess in the first attempt
            attempts[0] = ("states", attempts[0][1])
    start = time.perf_counter()
    failed = []  # (label, solver status) of each failed attempt
    for attempt, (label, (plugin, solver)) in enumerate(attempts):
        # a seed serves the first attempt; after a failure, start again from the planner's
        # guess with no duals
        result = problem.template.nlp.solve(
            problem.options.solver,
            plugin,
            solver,
            x0=seed if attempt == 0 else problem.x0,
            p=problem.parameters,
            lam_g0=duals if attempt == 0 else None,
        )
        if result.success:
            break
        failed.append((label, result.status))
    else:
        reached = iteration_limit(result.iterations, problem.options.max_iterations)
        raise diagnose(robot, problem, failed[-1][1], templates=templates, reached=reached)
    info = {
        "name": problem.options.solver,
        "status": result.status,
        "iterations": result.iterations,
        "solve_time_s": time.perf_counter() - start,
        # How the solve started: "cold", or from a previous plan's "solution" (NLP vectors)
        # or "states"; after failed attempts, each with its status, then the one that solved.
        "start": "".join(f"{name} failed ({why}), " for name, why in failed)
        + (f"then {label}" if failed else label),
        # The raw NLP vectors, so that a later solve of the same problem can warm start.
        "nlp_x": result.x.tolist(),
        "nlp_lam_g": result.lam_g.tolist(),
    }
    plan = assemble_plan(robot, problem.scene, problem.options, problem.states(result.x), info)
    return recheck(plan, result.status)


UNITS = {
    "sensor force": "N",
    "sensor torque": "N m",
    "damage force": "N",
    "servo torque": "N m",
    "shaft clearance": "m",
    "container clearance": "m",
    "rack clearance": "m",
}


def diagnose(
    robot: Robot,
    problem: GraspProblem,
    status: str,
    *,
    templates: dict | None = None,
    reached: str = "",
) -> PlanningError:
    """Explain a failed grasp: solve the elastic problem and name the limit that must give.

    Args:
        robot, problem: the failed grasp.
        status: the solver's status.
        templates: built problems to take the elastic problem from and keep it in
            (:func:`~hashi_plan.primitives.grasp.problem.build_grasp`'s).
        reached: how the solve ended beside its status
            (:func:`~hashi_plan.primitives.core.nlp.iteration_limit`).

    Returns:
        The :class:`PlanningError` to raise: the binding limit family, what the best grasp
        needs of it against what it allows, and the squeeze that grasp uses.
    """
    item, options = problem.scene.item, problem.options
    head = (
        f"no grasp of {item.name} within the limits ({options.solver} status {status!r}{reached})"
    )
    elastic = build_grasp(
        robot,
        item,
        replace(options, solver="ipopt"),
        elastic=True,
        scene=problem.scene,
        end_load=problem.end_load,
        templates=templates,
    )
    plugin, solver = solver_options(elastic.options)
    # The monotone barrier update, not the adaptive one the grasps are tuned for: with it
    # the elastic put-down of the cooked scallop's 90 degree stroke took 40 iterations
    # (2.3 s) where the adaptive took 286 (9.5 s), to the same slacks.
    solver = {**solver, "mu_strategy": "monotone", "bound_mult_init_method": "constant"}
    result = elastic.template.nlp.solve(
        "ipopt", plugin, solver, x0=elastic.x0, p=elastic.parameters
    )
    if not result.success:
        return _off_normal_squeeze(problem, head, status) or PlanningError(
            head + "; even with every limit relaxed no motion was found", status=status
        )
    relaxed = result.x[elastic.template.slack_index]
    slack = {name: float(v) for name, v in zip(SLACK_FAMILIES, relaxed, strict=True)}
    sensor_force, sensor_torque = sensor_limits(robot, options.sensor_limit)
    limits = {
        "sensor force": sensor_force,
        "sensor torque": sensor_torque,
        "damage force": item.damage_force,
        "servo torque": usable_limits(robot, options)["horn_torque"],
        "shaft clearance": robot.geometry.stick_radius,
        # the margin a container's rows keep (the rod's radius sets the scale without one)
        "container clearance": (
            problem.scene.container.margin
            if problem.scene.container is not None and problem.scene.container.margin > 0
            else robot.geometry.stick_radius
        ),
        "rack clearance": (
            problem.scene.rack.margin
            if problem.scene.rack is not None and problem.scene.rack.margin > 0
            else robot.geometry.stick_radius
        ),
    }
    name = binding_limit(slack, limits)
    states = elastic.states(result.x)
    squeeze = float(max(states[:, FORCE[0]][:, 2].max(), states[:, FORCE[1]][:, 2].max()))
    if name is None:
        return PlanningError(
            head + "; a relaxed problem needs no relaxation, so the failure is "
            "numerical: try the other solver",
            status=status,
        )
    if name in ("container clearance", "rack clearance"):
        where = (
            "container's walls or rim" if name == "container clearance" else "rack's rails or floor"
        )
        return PlanningError(
            f"{head}: the {where} bind; the best grasp brings the sticks "
            f"{slack[name] * 1e3:.1f} mm nearer to them than the {limits[name] * 1e3:.1f} mm "
            "margin allows",
            limit=name,
            needed=slack[name],
            allowed=limits[name],
            status=status,
        )
    unit = UNITS[name]
    return PlanningError(
        f"{head}: the {name} limit binds; the best grasp needs {limits[name] + slack[name]:.3g} "
        f"{unit} where the limit allows {limits[name]:.3g} {unit} (over by {slack[name]:.3g} "
        f"{unit}) with {squeeze:.3g} N squeeze",
        limit=name,
        needed=limits[name] + slack[name],
        allowed=limits[name],
        status=status,
    )


def _off_normal_squeeze(problem: GraspProblem, head: str, status: str) -> PlanningError | None:
    """The squeeze friction needs on a line off the normals (inside the cones), to explain a
    grasp that no relaxation of the elastic problem's limits (not friction) rescues.

    As in :func:`check_line_in_cones`, the squeeze ``a`` lies along the line; with contact
    ``i``'s share ``b_i`` of the weight its tangential part is ``sqrt(a^2 sin^2 alpha_i +
    b_i^2)``, inside the cone only if ``a >= b_i / sqrt((mu/s)^2 cos^2 alpha_i - sin^2
    alpha_i)`` (the shares by the lever rule, neglecting the socks' torsion).

    Returns:
        The error (``limit="friction cone"``, ``needed`` that squeeze [N]), or ``None`` if the
        line lies within a degree of both normals or the normals are not horizontal.
    """
    options = problem.options
    angles, shares, level = line_tilts(problem.scene)
    mu = problem.scene.item.friction / options.friction_margin
    if not level or max(angles) < np.radians(1.0):
        return None
    needed = max(
        share / np.sqrt((mu * np.cos(alpha)) ** 2 - np.sin(alpha) ** 2)
        for share, alpha in zip(shares, angles, strict=True)
    )
    return PlanningError(
        f"{head}; even with every limit relaxed no motion was found: the grasp line meets the "
        f"surface up to {np.degrees(max(angles)):.1f} deg off its normals, so friction (a cone "
        f"of {np.degrees(np.arctan(mu)):.1f} deg) holds the weight in the air only with at "
        f"least {needed:.3g} N squeeze",
        limit="friction cone",
        needed=needed,
        status=status,
    )


def _seed(robot: Robot, problem: GraspProblem, plan: Plan) -> tuple[np.ndarray, np.ndarray | None]:
    """A start for the solver from a previous plan: its exact NLP vectors ``(x, lam_g)`` when
    it carries them for a problem of the same size, else ``(x, None)`` with the states rebuilt
    from its trajectories."""
    if plan.knots != len(problem.scene.times):
        raise PlanningError(
            f"warm start has {plan.knots} knots, the problem {len(problem.scene.times)}"
        )
    nlp = problem.template.nlp
    nlp_x, nlp_lam = plan.solver.get("nlp_x"), plan.solver.get("nlp_lam_g")
    for name, values in (("nlp_x", nlp_x), ("nlp_lam_g", nlp_lam)):
        bad = 0 if values is None else int(np.sum(~np.isfinite(np.asarray(values, dtype=float))))
        if bad:
            raise InputError(f"warm start's solver.{name} has {bad} non-finite values")
    if (
        nlp_x is not None
        and len(nlp_x) == nlp.nx
        and nlp_lam is not None
        and len(nlp_lam) == nlp.ng
    ):
        return np.asarray(nlp_x, dtype=float), np.asarray(nlp_lam, dtype=float)
    states = np.zeros((plan.knots, NX))
    for k in range(plan.knots):
        r_wg = Rotation.from_quat(plan.base_quaternion[k], scalar_first=True).as_matrix()
        for stick in (0, 1):
            contact = problem.scene.contacts[stick]
            r_cg = np.column_stack([*contact.tangents, contact.normal])
            states[k, STICK[stick]] = tree_coordinates(robot, stick, plan.sticks[stick].joints[k])
            states[k, FORCE[stick]] = r_cg.T @ r_wg.T @ plan.sticks[stick].contact_force[k]
            states[k, TORSION[stick]] = plan.sticks[stick].contact_torsion[k]
        states[k, SUPPORT] = plan.support_force[k]
    x = problem.x0.copy()
    x[problem.template.x_index] = states
    return x, None
