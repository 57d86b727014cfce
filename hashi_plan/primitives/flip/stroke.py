"""One turn of the item on the support about one grasp line: solved, diagnosed when it has
no solution, and assembled with its approach, close and retreat.

:func:`~hashi_plan.primitives.flip.solve.plan_flip` takes one such stroke, and
:mod:`~hashi_plan.primitives.flip.regrasp` two with a regrasp between them.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import LimitError, PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.diagnosis import binding_limit
from hashi_plan.primitives.core.nlp import solve_set_up
from hashi_plan.primitives.core.plan_record import item_record, plan_geometry
from hashi_plan.primitives.core.plan_rows import stick_trajectory
from hashi_plan.primitives.core.sequence import free_motion
from hashi_plan.primitives.core.setup import NlpResult, built_problems
from hashi_plan.primitives.flip.problem import FlipOptions, FlipProblem, build_flip
from hashi_plan.primitives.flip.setup import FlipSetup, contact_joints, flip_setup
from hashi_plan.primitives.flip.template import FORCE, SUPPORT, TORSION, WHERE
from hashi_plan.primitives.grasp.assemble import plan_limits
from hashi_plan.robot.limits import sensor_limits
from hashi_plan.robot.model import Robot


def flip_stroke(
    robot: Robot, item: Item, options: FlipOptions, **pose
) -> tuple[FlipSetup, list[Plan], dict]:
    """One turn about one grasp line, as plans in order: approach, close (the socks moving
    straight along the contact normals), the squeeze, the turn and its ending, and (place) the
    socks backed off along their normals.

    Args:
        pose: where and how the item rests and is pinched, passed to
            :func:`~hashi_plan.primitives.flip.setup.flip_setup` (``tilt``, ``line_height``,
            ``centre_xy``).

    Returns:
        The setup, the plans, and the solver's report.

    Raises:
        PlanningError: as :func:`plan_flip`.
    """
    setup = flip_setup(robot, item, options, **pose)
    kept = built_problems(robot)
    problem = build_flip(robot, item, setup.start, setup.track, options, templates=kept)
    try:
        result, info = solve_flip(problem, options.solver, options.max_iterations)
    except PlanningError as err:
        raise _diagnosis(robot, item, setup, options, err) from err
    states = result.x[problem.template.states]
    turn = assemble_flip(robot, item, setup, problem, states, info, options)
    pieces = []
    for phase, frm, to in (("approach", "open", "pre"), ("close", "pre", "touch")):
        joints = [
            np.stack([contact_joints(robot, setup.scene, k, where) for k in (0, 1)])
            for where in (frm, to)
        ]
        pieces.append(free_motion(robot, *joints, turn, 0, item, phase=phase, straight=True))
    pieces.append(turn)
    if options.end == "place":
        pieces.append(_retreat(robot, item, turn, options))
    return setup, pieces, info


def solve_flip(problem: FlipProblem, solver: str, iterations: int) -> tuple[NlpResult, dict]:
    """One solve of a built flip with ``solver``
    (:func:`~hashi_plan.primitives.core.nlp.solve_set_up`, IPOPT with its unscaled retry)."""
    return solve_set_up(
        problem.template.nlp, solver, iterations, x0=problem.x0, p=problem.parameters
    )


def _diagnosis(
    robot: Robot, item: Item, setup: FlipSetup, options: FlipOptions, err: PlanningError
) -> PlanningError:
    """Why no flip exists: the elastic problem's largest slack names the limit that binds and
    by how much (or, if even that fails, the solver's status)."""
    mu = {
        "support friction": item.support_friction / options.grasp.friction_margin,
        "sock friction": item.friction / options.grasp.friction_margin,
        "damage force": item.damage_force,
        "sensor torque": sensor_limits(robot, options.grasp.sensor_limit)[1],
    }
    unit = {"damage force": " N", "sensor torque": " N m"}
    try:
        elastic = build_flip(
            robot, item, setup.start, setup.track, options, True, templates=built_problems(robot)
        )
        solution, _ = solve_flip(elastic, "ipopt", options.max_iterations)
    except PlanningError:
        return PlanningError(
            f"no flip of the {item.name} within the limits: {err}", limit="flip", status=err.status
        )
    excess = {name: float(solution.x[i]) for name, i in elastic.template.slack.items()}
    name = binding_limit(excess, mu)
    if name is None:
        return PlanningError(
            f"no flip of the {item.name}: the solver failed ({err}) though the limits allow one",
            limit="flip",
            status=err.status,
        )
    needed, allowed = mu[name] + excess[name], mu[name]
    what = {
        "support friction": "the support's friction coefficient (with margin)",
        "sock friction": "the socks' friction coefficient (with margin)",
        "damage force": "a squeeze",
        "sensor torque": "a sensor torque",
    }[name]
    return PlanningError(
        f"no flip of the {item.name} by turning it on the support about its grasp line: it needs "
        f"{what} of {needed:.3g}{unit.get(name, '')}; the limit is {allowed:.3g}"
        f"{unit.get(name, '')}",
        limit=name,
        needed=needed,
        allowed=allowed,
        status=err.status,
    )


def assemble_flip(
    robot: Robot,
    item: Item,
    setup: FlipSetup,
    problem: FlipProblem,
    states: np.ndarray,
    info: dict,
    options: FlipOptions,
) -> Plan:
    """The squeeze, the turn and its ending as a plan, every quantity in the world frame
    (``states``: the solved state at each knot, ``(K, NX)``)."""
    track = problem.track
    n = len(track.times)
    r_wg = track.base_rotation[0]
    to_w = lambda k, v: track.base_position[k] + r_wg @ v  # noqa: E731
    sticks = []
    for i in (0, 1):
        normal_item = -item.normal_at(problem.points[i])
        sticks.append(
            stick_trajectory(
                robot,
                i,
                x=states[:, 3 * i : 3 * i + 3],
                force=states[:, FORCE[i]],
                torsion=states[:, TORSION[i]],
                normal=track.rotation @ normal_item,
                surface=track.centre + track.rotation @ problem.points[i],
                gravity=track.gravity,
                base_position=track.base_position,
                base_rotation=track.base_rotation,
                contact_stiffness=item.contact_stiffness,
                active=np.ones(n, bool),
            )
        )
    world = lambda v: np.asarray(v) @ r_wg.T  # noqa: E731
    where = []
    for k in range(n):
        ends = track.support[k]
        if np.all(np.isfinite(ends)):
            lam = float(states[k, WHERE])
            where.append(to_w(k, ends[0] + lam * (ends[1] - ends[0])))
        else:
            where.append(to_w(k, track.centre[k]))  # carries no force
    base_quaternion = Rotation.from_matrix(r_wg).as_quat(scalar_first=True)
    quats = Rotation.from_matrix(np.einsum("ij,kjl->kil", r_wg, track.rotation))
    return Plan(
        kind="flip",
        t=track.times.copy(),
        phases=track.phases,
        base_position=track.base_position.copy(),
        base_quaternion=np.tile(base_quaternion, (n, 1)),
        object_position=np.array([to_w(k, track.centre[k]) for k in range(n)]),
        object_quaternion=quats.as_quat(scalar_first=True),
        object_velocity=world(track.velocity) + track.base_velocity,
        object_acceleration=world(track.acceleration) + track.base_acceleration,
        object_angular_velocity=world(track.angular_velocity),
        object_angular_acceleration=world(track.angular_acceleration),
        support_force=world(states[:, SUPPORT]),
        support_point=np.array(where),
        base_acceleration=track.base_acceleration.copy(),
        sticks=(sticks[0], sticks[1]),
        geometry=plan_geometry(robot),
        item=item_record(item),
        limits={
            **plan_limits(robot, setup.scene, options.grasp),
            "min_normal_force": options.min_normal_force,
        },
        solver={"flip": info, **info},
        options={
            "grasp": asdict(options.grasp),
            "flip": {
                "end": options.end,
                "angle": float(options.angle),
                "duration": float(options.duration),
                "line_offset": setup.line_offset,
            },
        },
    )


def _retreat(robot: Robot, item: Item, plan: Plan, options: FlipOptions) -> Plan:
    """Back the released socks off along their normals by the grasp's open distance."""
    goal = []
    r_wg = Rotation.from_quat(plan.base_quaternion[-1], scalar_first=True).as_matrix()
    for i in (0, 1):
        stick = plan.sticks[i]
        tip = stick.tip[-1] - options.grasp.open_distance * stick.contact_normal[-1]
        tip_g = r_wg.T @ (tip - plan.base_position[-1])
        try:
            goal.append(robot.sticks[i].ik(robot.tip_in_mount(i, tip_g[None]))[0])
        except LimitError as err:
            raise PlanningError(f"stick {i} cannot back off after the flip: {err}") from err
    start = np.stack([s.joints[-1] for s in plan.sticks])
    return free_motion(robot, start, np.stack(goal), plan, -1, item, phase="retreat", straight=True)
