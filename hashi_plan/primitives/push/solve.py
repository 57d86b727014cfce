"""A push planned: the sticks placed on the push's path by their closed-form IK, the plan
assembled and re-checked (:func:`plan_push`).

The gripper's x axis lies along the push, so stick 0 is behind the item; the arm sets the
gripper so that stick 0's tip, upright at :data:`PUSH_TRAVEL` of platform travel, touches the
contact, and carries it along the push; stick 1 stands ``raise_idle`` higher, clear over the
item. Nothing here is an optimisation: the push's forces are its statics
(:mod:`~hashi_plan.primitives.push.problem`), and the sticks' joints the exact IK of their tips.
"""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import LimitError, PlanningError
from hashi_plan.items import Item, signed_distance
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.interrupt import interruptible
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.core.plan_record import hardware_limits, item_record, plan_geometry
from hashi_plan.primitives.core.plan_rows import stick_trajectory
from hashi_plan.primitives.core.recheck import recheck
from hashi_plan.primitives.core.scene import GRAVITY, GRIPPER_DOWN
from hashi_plan.primitives.core.stick_model import tree_coordinates
from hashi_plan.primitives.push.problem import PushOptions, PushProblem, build_push, push_layout
from hashi_plan.primitives.push.turn import build_turning_push, rotate_z
from hashi_plan.robot.geometry import tip_bending_stiffness
from hashi_plan.robot.model import Robot

#: The pushing stick's platform travel [m]: low in its range, so that the idle stick can stand
#: higher and the pusher can still press.
PUSH_TRAVEL = 0.030


@interruptible()
def plan_push(
    robot: Robot, item: Item, options: PushOptions | None = None, *, distance: float
) -> Plan:
    """Plan a push of ``item`` by ``distance`` [m] along ``options.direction``.

    Raises:
        InputError: bad options or distance (naming the value and the range).
        PlanningError: the contact outside its friction cone, a push that tips the item, a
            tip out of reach, the idle stick not clear of the item, or any limit the plan's
            re-check finds exceeded (naming it).
    """
    options = options or PushOptions()
    start = time.perf_counter()
    if options.turn != 0.0:
        return _plan_turning(robot, item, options, distance, start)
    g = robot.geometry
    problem = build_push(item, options, distance, sock_radius=g.sock_radius)
    r_wg = Rotation.from_euler("z", options.direction).as_matrix() @ GRIPPER_DOWN
    push_tip = robot.tip_in_gripper(0, robot.sticks[0].fk([PUSH_TRAVEL, 0.0, 0.0]))
    idle_tip = robot.tip_in_gripper(
        1, robot.sticks[1].fk([PUSH_TRAVEL - options.raise_idle, 0.0, 0.0])
    )
    touch_w = problem.contact_point - g.sock_radius * problem.normal
    base = touch_w - r_wg @ push_tip + (problem.com - problem.com[0])  # carried along
    normal_g = r_wg.T @ problem.normal
    k = 1.0 / (1.0 / item.contact_stiffness + 1.0 / tip_bending_stiffness(g))
    press = (problem.force @ problem.normal) / k  # the sock pressed in by its force
    tips = (
        _pusher_path(problem, options, push_tip, normal_g, press),
        np.tile(idle_tip, (len(base), 1)),
    )
    _check_idle_clear(problem, base, r_wg, tips[1], g.sock_radius, options)
    count = len(problem.times)
    rotation = np.tile(r_wg, (count, 1, 1))
    gravity = (GRAVITY - problem.acceleration) @ r_wg  # R^T (g - a): the gripper moves with it
    surface_g = (problem.contact_point - problem.com[0] + problem.com - base) @ r_wg
    active = np.array([p == "push" for p in problem.phases])
    sticks = []
    for stick in (0, 1):
        joints = _ik(robot, stick, tips[stick], problem)
        pushing = stick == 0
        sticks.append(
            stick_trajectory(
                robot,
                stick,
                x=tree_coordinates(robot, stick, joints),
                force=(problem.force @ r_wg) if pushing else np.zeros((count, 3)),
                torsion=np.zeros(count),
                normal=np.tile(normal_g, (count, 1)),
                surface=surface_g,
                gravity=gravity,
                base_position=base,
                base_rotation=rotation,
                contact_stiffness=item.contact_stiffness,
                active=active if pushing else np.zeros(count, dtype=bool),
            )
        )
    quaternion = Rotation.from_matrix(problem.item_rotation).as_quat(scalar_first=True)
    return _push_plan(
        robot,
        item,
        options,
        distance,
        start,
        sticks,
        t=problem.times.copy(),
        phases=problem.phases,
        base_position=base,
        base_quaternion=np.tile(Rotation.from_matrix(r_wg).as_quat(scalar_first=True), (count, 1)),
        object_position=problem.com,
        object_quaternion=np.tile(quaternion, (count, 1)),
        object_velocity=problem.velocity,
        object_acceleration=problem.acceleration,
        object_angular_velocity=np.zeros((count, 3)),
        object_angular_acceleration=np.zeros((count, 3)),
        support_force=problem.support_force,
        support_point=problem.support_point,
    )


def _plan_turning(
    robot: Robot, item: Item, options: PushOptions, distance: float, start: float
) -> Plan:
    """A push that turns the item (:mod:`~hashi_plan.primitives.push.turn`): both socks on
    its trailing face, the gripper's x axis along it, upright at :data:`PUSH_TRAVEL`; the arm
    carries the gripper with the item, along its path and turning with it."""
    g = robot.geometry
    layout = push_layout(item, options, distance, sock_radius=g.sock_radius)
    push = build_turning_push(item, options, distance, sock_radius=g.sock_radius, layout=layout)
    touch_w = push.points - g.sock_radius * push.normal
    r_wg0, base0, rotation, base, base_acceleration = _carried_gripper(robot, push, touch_w)
    count = len(push.times)
    gravity = np.einsum("kji,kj->ki", rotation, GRAVITY - base_acceleration)
    normal_g = r_wg0.T @ push.normal
    k_contact = 1.0 / (1.0 / item.contact_stiffness + 1.0 / tip_bending_stiffness(g))
    active = np.array([p == "push" for p in push.phases])
    sticks = []
    for stick in (0, 1):
        tip_g = r_wg0.T @ (touch_w[stick] - base0)
        force_g = np.einsum("kji,kj->ki", rotation, push.forces[stick])
        press = (force_g @ normal_g) / k_contact
        tips = _pusher_path(push, options, tip_g, normal_g, press)
        joints = _ik(robot, stick, tips, push)
        sticks.append(
            stick_trajectory(
                robot,
                stick,
                x=tree_coordinates(robot, stick, joints),
                force=force_g,
                torsion=np.zeros(count),
                normal=np.tile(normal_g, (count, 1)),
                surface=np.tile(r_wg0.T @ (push.points[stick] - base0), (count, 1)),
                gravity=gravity,
                base_position=base,
                base_rotation=rotation,
                contact_stiffness=item.contact_stiffness,
                active=active,
            )
        )
    return _push_plan(
        robot,
        item,
        options,
        distance,
        start,
        sticks,
        t=push.times.copy(),
        phases=push.phases,
        base_position=base,
        base_quaternion=Rotation.from_matrix(rotation).as_quat(scalar_first=True),
        object_position=push.com,
        object_quaternion=Rotation.from_matrix(
            np.einsum("kij,jl->kil", _turns(push.turned), push.item_rotation)
        ).as_quat(scalar_first=True),
        object_velocity=push.velocity,
        object_acceleration=push.acceleration,
        object_angular_velocity=np.column_stack([np.zeros((count, 2)), push.omega]),
        object_angular_acceleration=np.column_stack([np.zeros((count, 2)), push.alpha]),
        support_force=push.support_force,
        support_point=push.support_point,
        support_torque=push.support_torque,
        base_acceleration=base_acceleration,
    )


def _push_plan(
    robot: Robot,
    item: Item,
    options: PushOptions,
    distance: float,
    start: float,
    sticks: list,
    **motion,
) -> Plan:
    """The push's plan from its sticks' rows and the item's and gripper's ``motion`` (the
    :class:`~hashi_plan.plan.schema.Plan` fields that differ between pushes), with the
    records every push carries, re-checked; ``start`` the planning's start
    (``time.perf_counter``)."""
    plan = Plan(
        kind="push",
        sticks=(sticks[0], sticks[1]),
        geometry=plan_geometry(robot),
        item=item_record(item),
        limits=_limits(robot, item, options),
        solver={
            "name": "closed form",
            "status": "statics and IK",
            "iterations": 0,
            "solve_time_s": time.perf_counter() - start,
        },
        options={**asdict(options), "distance": distance},
        **motion,
    )
    return recheck(plan, "statics and IK")


def _carried_gripper(robot: Robot, push, touch_w: np.ndarray) -> tuple:
    """The gripper carried with a turning item: its rotation at rest (its x axis along the
    face, stick 0 at the -x end, both sticks upright at :data:`PUSH_TRAVEL` about the touching
    tips ``touch_w``) and origin there, and at every knot its rotation ``(K, 3, 3)``, origin
    and acceleration ``(K, 3)``: the item's motion applied to it, ``a = a_c + alpha z x r -
    omega^2 r`` for the origin's ``r`` from the centre of mass."""
    along_face = np.cross([0.0, 0.0, 1.0], push.normal)
    r_wg0 = Rotation.from_euler("z", np.arctan2(along_face[1], along_face[0])).as_matrix()
    r_wg0 = r_wg0 @ GRIPPER_DOWN
    upright = [robot.tip_in_gripper(k, robot.sticks[k].fk([PUSH_TRAVEL, 0.0, 0.0])) for k in (0, 1)]
    base0 = touch_w.mean(axis=0) - r_wg0 @ np.mean(upright, axis=0)
    rotation = np.einsum("kij,jl->kil", _turns(push.turned), r_wg0)
    offset = rotate_z(base0 - push.com[0], push.turned)
    spin = np.cross([0.0, 0.0, 1.0], offset)
    acceleration = (
        push.acceleration + push.alpha[:, None] * spin - push.omega[:, None] ** 2 * offset
    )
    acceleration[:, 2] = push.acceleration[:, 2]
    return r_wg0, base0, rotation, push.com + offset, acceleration


def _turns(angles: np.ndarray) -> np.ndarray:
    """Rotations about z by ``angles`` ``(K,)`` [rad], ``(K, 3, 3)``."""
    return Rotation.from_euler("z", np.asarray(angles)[:, None]).as_matrix()


def _pusher_path(problem: PushProblem, options: PushOptions, tip, normal_g, press):
    """The pushing tip in the gripper frame ``(K, 3)``: from its standoff to the touch over the
    approach, pressed in by its force along the push, back to the standoff over the retreat."""
    standoff = tip - options.standoff * normal_g
    times, phases = problem.times, problem.phases
    approach_end = options.approach
    retreat_start = options.approach + options.duration
    path = []
    for t, phase, pressed in zip(times, phases, press, strict=True):
        if phase == "approach":
            s = min_jerk(t / approach_end)[0]
        elif phase == "retreat" or t >= retreat_start:
            s = 1.0 - min_jerk(min((t - retreat_start) / options.retreat, 1.0))[0]
        else:
            s = 1.0
        path.append(standoff + s * (tip - standoff) + pressed * normal_g)
    return np.array(path)


def _ik(robot: Robot, stick: int, tips: np.ndarray, problem: PushProblem) -> np.ndarray:
    """The stick's joints at every knot, by the closed-form IK.

    Raises:
        PlanningError: a tip out of reach (naming the stick, the knot's time and the limit).
    """
    try:
        return robot.sticks[stick].ik(robot.tip_in_mount(stick, tips))
    except LimitError as err:
        knot = getattr(err, "index", None)
        when = "" if knot is None else f" at t = {problem.times[int(knot)]:.2f} s"
        raise PlanningError(
            f"stick {stick} cannot reach its push path{when}: {err}", limit=err.limit
        ) from err


def _check_idle_clear(problem, base, r_wg, idle_g, sock_radius, options) -> None:
    """Refuse a push whose idle stick's sock would touch the item.

    Raises:
        PlanningError: ``limit="shaft clearance"``, naming the gap.
    """
    item = problem.item
    sock_w = base + idle_g @ r_wg.T
    local = (sock_w - problem.com) @ problem.item_rotation  # item frame (it does not turn)
    gap = signed_distance(item.shape, item.half_extents, item.axis, local) - sock_radius
    clear = options.grasp.support_clearance
    if gap.min() < clear:
        raise PlanningError(
            f"stick 1's sock comes {max(gap.min(), 0.0) * 1e3:.1f} mm from the {item.name} "
            f"(at least {clear * 1e3:.1f} mm wanted): raise it further (raise_idle)",
            limit="shaft clearance",
        )


def _limits(robot: Robot, item: Item, options: PushOptions) -> dict:
    """The ``limits`` block of a push: what the re-check holds it to."""
    g, grasp = robot.geometry, options.grasp
    # the pushing rod's axis kept clear of the item over its height, from the sock's top
    top = 2.0 * item.support(np.array([0.0, 0.0, 1.0]))
    heights = list(np.linspace(g.sock_radius, max(top, g.sock_radius) + g.sock_radius, 3))
    return {
        **hardware_limits(robot, grasp, "range"),
        "friction_margin": options.friction_margin,
        "damage_force": item.damage_force,
        "support_height": grasp.support_height,
        "support_clearance": grasp.support_clearance,
        "min_squeeze": 0.0,
        "grasp_shaft_heights": [float(h) for h in heights],
    }
