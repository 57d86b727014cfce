"""Solve the grasp problem and turn the solution into a :class:`~hashi_plan.plan.Plan`.

``plan_grasp`` is the thin wrapper a user calls. Before solving it checks two necessary
conditions that decide most infeasible grasps in closed form: that a squeeze along the grasp
line lies in the friction cones, and the squeeze friction needs against the squeeze the sensor
torque, sensor force and damage limits allow. After solving it re-checks the plan with
:func:`hashi_plan.plan.check.check_plan`; a plan that violates a limit is never returned.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.diagnosis import binding_limit
from hashi_plan.primitives.core.interrupt import interruptible
from hashi_plan.primitives.core.nlp import iteration_limit
from hashi_plan.primitives.core.recheck import recheck
from hashi_plan.primitives.core.scene import GRAVITY, Scene
from hashi_plan.primitives.core.setup import built_problems
from hashi_plan.primitives.core.stick_model import stick_function, tree_coordinates
from hashi_plan.primitives.grasp.assemble import assemble_plan
from hashi_plan.primitives.grasp.knot import FORCE, NX, STICK, SUPPORT, TORSION
from hashi_plan.primitives.grasp.problem import (
    GraspOptions,
    GraspProblem,
    build_grasp,
    build_scene,
    check_grasp_options,
)
from hashi_plan.primitives.grasp.solvers import cold_attempts, solver_options, warm_solver_options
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
    if scene is None:
        scene = build_scene(robot, item, options)
    # the closed-form refusals need the scene only, not the NLP
    check_line_in_cones(scene, options)
    check_squeeze_budget(robot, scene, options)
    templates = built_problems(robot)
    problem = build_grasp(robot, item, options, scene=scene, end_load=end_load, templates=templates)
    return solve_grasp(robot, problem, warm_start=warm_start, templates=templates)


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
    from dataclasses import replace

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


def _line_tilts(scene: Scene) -> tuple[list[float], tuple[float, float], bool]:
    """Each contact's angle between its normal and the push along the grasp line [rad], its
    share of the weight by the lever rule [N], and whether both normals are horizontal."""
    p0, p1 = (c.point for c in scene.contacts)
    span = float(np.linalg.norm(p1 - p0))
    line = (p1 - p0) / span
    along = float((scene.com_in_gripper - p0) @ line)
    weight = scene.item.mass * float(np.linalg.norm(GRAVITY))
    angles = [
        float(np.arccos(np.clip(contact.normal @ push, -1.0, 1.0)))
        for contact, push in zip(scene.contacts, (line, -line), strict=True)
    ]
    down = scene.base(0.0).rotation.T @ GRAVITY / np.linalg.norm(GRAVITY)  # gripper frame
    level = all(abs(contact.normal @ down) < 1e-9 for contact in scene.contacts)
    return angles, (weight * (span - along) / span, weight * along / span), level


def check_line_in_cones(scene: Scene, options: GraspOptions) -> None:
    """Refuse in closed form a grasp line that leaves a contact's friction cone.

    Once lifted, the base moves straight up, so the horizontal forces on the item cancel; with
    both normals horizontal (an upright item, a horizontal line) the socks' torsion has no
    vertical moment, so those forces lie along the line through the contacts. A squeeze along
    it meets contact ``i``'s normal at ``alpha_i`` and its tangential part is at least
    ``a sin alpha_i``, within the smooth cone ``(mu / s) a cos alpha_i`` (which holds the
    planner's pyramid) only if ``tan alpha_i < mu / s``.

    Raises:
        PlanningError: ``limit="friction cone"``, ``needed`` the larger angle [rad],
            ``allowed`` the cone's half angle [rad].
    """
    angles, _, level = _line_tilts(scene)
    cone = float(np.arctan(scene.item.friction / options.friction_margin))
    stick = int(np.argmax(angles))
    if level and angles[stick] >= cone:
        raise PlanningError(
            f"no grasp of {scene.item.name} on this line: it meets the surface "
            f"{np.degrees(angles[stick]):.1f} deg off the normal at stick {stick}'s contact, "
            f"outside the friction cone ({np.degrees(cone):.1f} deg: friction "
            f"{scene.item.friction:g} with margin {options.friction_margin:g}), so a squeeze "
            "along it slips",
            limit="friction cone",
            needed=angles[stick],
            allowed=cone,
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
    angles, shares, level = _line_tilts(problem.scene)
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


def check_squeeze_budget(robot: Robot, scene: Scene, options: GraspOptions) -> None:
    """Refuse in closed form a grasp whose friction needs more squeeze than the limits allow.

    Needed: once the support lets go, the sticks carry ``F = -m g_eff``. Its part across the
    grasp axis is carried by friction, at most ``(mu/s)(n0 + n1)``, and its part along the axis
    is ``n0 - n1``, so the larger normal force is at least ``(|F_perp| s / mu + |F_par|) / 2``.
    Allowed: the squeeze at which the sensor torque (or force) of a pure normal force reaches its
    limit at the touching pose, the item's damage force. The allowance ignores the tangential
    forces' own sensor load, so it is an upper bound: a grasp refused here is impossible.

    Raises:
        PlanningError: naming the binding limit, the squeeze needed and the squeeze allowed.
    """
    item = scene.item
    mu = item.friction / options.friction_margin
    axis = scene.contacts[1].normal
    needed, when = 0.0, 0.0
    for k, (t, base) in enumerate(zip(scene.times, scene.knot_bases, strict=True)):
        if k < scene.index("lift"):
            continue
        load = (
            -item.mass * base.rotation.T @ (GRAVITY - base.point_acceleration(scene.com_in_gripper))
        )
        along = float(load @ axis)
        across = float(np.linalg.norm(load - along * axis))
        value = 0.5 * (across / mu + abs(along))
        if value > needed:
            needed, when = value, float(t)
    sensor_force, sensor_torque = sensor_limits(robot, options.sensor_limit)
    allowed = {"damage force": item.damage_force}
    for stick in (0, 1):
        joints = robot.sticks[stick].ik(robot.tip_in_mount(stick, scene.contacts[stick].touch))
        x = tree_coordinates(robot, stick, joints)
        f = stick_function(robot, stick)
        normal = scene.contacts[stick].normal
        g_eff = scene.base(0.0).rotation.T @ GRAVITY
        w0 = np.asarray(f(x, np.zeros(3), np.zeros(3), 0.0, normal, g_eff)[3]).ravel()
        w1 = np.asarray(f(x, np.zeros(3), normal, 0.0, normal, g_eff)[3]).ravel() - w0
        for name, rows, limit in (
            ("sensor force", slice(0, 3), sensor_force),
            ("sensor torque", slice(3, 6), sensor_torque),
        ):
            per_newton = np.abs(w1[rows])
            room = limit - np.abs(w0[rows])
            with np.errstate(divide="ignore"):
                value = float(np.min(np.where(per_newton > 0, room / per_newton, np.inf)))
            allowed[name] = min(allowed.get(name, np.inf), value)
    limit, value = min(allowed.items(), key=lambda kv: kv[1])
    if needed > value:
        # the measuring range is not the sensors' strength: say how to plan past it
        past = limit == "sensor torque" and options.sensor_limit == "range"
        hint = " (its measuring range; sensor_limit='proof' plans past it)" if past else ""
        raise PlanningError(
            f"grasping {item.name} needs {needed:.3g} N squeeze at a contact (friction "
            f"{item.friction:g} with margin {options.friction_margin:g}, at t = {when:.2f} s); "
            f"the {limit} limit allows {value:.3g} N{hint}",
            limit=limit,
            needed=needed,
            allowed=value,
        )
