"""Every re-check of ``check_plan`` shown to fire, and to hold its tolerance.

From valid plans (a grasp, a roll, a flip), each case perturbs one field (a trajectory, or the
limit the plan records) so that its check is exceeded just past its tolerance, and just
inside it. Past, the findings are exactly the expected ones, by their typed identifiers
(check, stick), at the perturbed knot where there is one; inside, there are none. The peaks
the limits are set against come from the file's own fields (the recorded wrench, normal
forces, joints) or from finite differences of the kinematics, not from the checker.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.container import Container
from hashi_plan.items import load_item
from hashi_plan.plan.check import PATH_TOL, TOL, TURN_TOL, Check, check_plan
from hashi_plan.plan.check_sliding import RELATIVE_TOL
from hashi_plan.planner import Planner
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.push.problem import PushOptions
from hashi_plan.primitives.push.solve import plan_push
from hashi_plan.rack import Rack

EPS = 1e-3  # how far past or inside a tolerance, as a share of it (or of a unit)


@pytest.fixture(scope="module")
def plans(paper_robot):
    planner = Planner(paper_robot)
    return {
        "grasp": planner.grasp("grape"),
        "roll": planner.roll("grape", np.radians(30.0), "z"),
        "flip": planner.flip("sushi_roll"),
        "container": planner.grasp(
            "grape", GraspOptions(container=Container(inner=(0.04, 0.04), height=0.03))
        ),
        "push": plan_push(planner.robot, load_item("salmon_sashimi"), PushOptions(), distance=0.03),
        "rack": planner.grasp(
            "raw_scallop", GraspOptions(wrist_tilt=np.pi / 2, rack=Rack(slot=0.02, height=0.025))
        ),
    }


def _stick(plan, index, **fields):
    sticks = list(plan.sticks)
    sticks[index] = dataclasses.replace(sticks[index], **fields)
    return dataclasses.replace(plan, sticks=tuple(sticks))


def _limits(plan, **changes):
    return dataclasses.replace(plan, limits={**plan.limits, **changes})


def _item(plan, **changes):
    return dataclasses.replace(plan, item={**plan.item, **changes})


def _stick_geometry(plan, index, change):
    """``plan`` with ``change(geometry of stick index)`` applied to a deep copy."""
    geometry = dict(plan.geometry)
    sticks = [dict(s) for s in geometry["sticks"]]
    sticks[index] = change(_deep(sticks[index]))
    geometry["sticks"] = sticks
    return dataclasses.replace(plan, geometry=geometry)


def _deep(value):
    if isinstance(value, dict):
        return {k: _deep(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep(v) for v in value]
    return value


def _shifted(plan, k, offset):
    """Everything in the world at knot ``k`` moved rigidly by ``offset`` [m]: the gripper, the
    item, the sticks' points; what is relative does not change."""
    move = lambda a: _at(a, k, a[k] + offset)  # noqa: E731
    sticks = tuple(
        dataclasses.replace(
            s,
            tip=move(s.tip),
            contact_point=move(s.contact_point),
            contact_surface_point=move(s.contact_surface_point),
            sensor_origin=move(s.sensor_origin),
        )
        for s in plan.sticks
    )
    support = None if plan.support_point is None else move(plan.support_point)
    return dataclasses.replace(
        plan,
        base_position=move(plan.base_position),
        object_position=move(plan.object_position),
        support_point=support,
        sticks=sticks,
    )


def _at(array, k, value):
    out = np.array(array, dtype=float, copy=True)
    out[k] = value
    return out


def _normal_forces(stick):
    return np.einsum("ki,ki->k", stick.contact_force, stick.contact_normal)


def _findings(plan):
    return {(f.check, f.stick) for f in check_plan(plan)}


# -- the cases: name -> (fixture, perturb(plan, past) -> (plan, expected findings, knot))


def _base_at_rest(plan, past):
    k = plan.phases.index("roll") + 5
    offset = TOL["position"] * (1 + EPS if past else 0.5) * np.array([1.0, 0.0, 0.0])
    return _shifted(plan, k, offset), {(Check.BASE_AT_REST, None)}, k


def _common_spin(plan, past):
    from hashi_plan.plan.check import common_spin

    peak = float(np.max(common_spin(plan)))
    bound = peak - (1e-6 * (1 + EPS) if past else 0.5e-6)
    return _limits(plan, max_drill_rate=bound), {(Check.COMMON_SPIN, None)}, None


def _item_path(plan, past):
    k = plan.knots - 1
    offset = PATH_TOL * (1 + EPS if past else 0.5) * np.array([0.0, 1.0, 0.0])
    return _shifted(plan, k, offset), {(Check.ITEM_PATH, None)}, k


def _item_turn(plan, past):
    k = plan.knots - 1
    turn = Rotation.from_rotvec([0.0, 0.0, TURN_TOL * (1 + EPS if past else 0.5)])
    quats = plan.object_quaternion.copy()
    turned = turn * Rotation.from_quat(quats[k], scalar_first=True)
    quats[k] = turned.as_quat(scalar_first=True)
    return dataclasses.replace(plan, object_quaternion=quats), {(Check.ITEM_TURN, None)}, k


def _joint_range(plan, past):
    travel = plan.sticks[1].joints[:, 0]
    k = int(np.argmax(travel))
    top = travel[k] - (1e-9 * (1 + 10 * EPS) if past else 0.5e-9)

    def change(g):
        g["travel_limits"] = [g["travel_limits"][0], top]
        return g

    return _stick_geometry(plan, 1, change), {(Check.JOINT_RANGE, 1)}, k


def _linkage(plan, past):
    if not past:  # nothing between closing and not closing: the plan as it is
        return plan, set(), None

    def change(g):
        g["horns"]["pitch"]["linkage"] *= 0.2  # too short to reach the stick's joint
        return g

    return _stick_geometry(plan, 0, change), {(Check.LINKAGE, 0)}, 0


def _tip_kinematics(plan, past):
    shift = TOL["position"] * (1 + EPS if past else 0.5)

    def change(g):
        pivot = np.array(g["pivot_in_gripper"], dtype=float)
        pivot[0, 3] += shift
        g["pivot_in_gripper"] = pivot.tolist()
        return g

    return _stick_geometry(plan, 0, change), {(Check.TIP_KINEMATICS, 0)}, None


def _ticks(plan, past):
    k = plan.knots // 2
    ticks = plan.sticks[1].ticks.copy()
    ticks[k, 2] += 1 if past else 0  # integers: one tick is the least change
    return _stick(plan, 1, ticks=ticks), {(Check.TICKS, 1)}, k


def _tick_limits(plan, past):
    ticks = plan.sticks[0].ticks[:, 1]
    k = int(np.argmax(ticks))

    def change(g):
        g["servos"]["pitch"]["tick_max"] = int(ticks[k]) - (1 if past else 0)
        return g

    return _stick_geometry(plan, 0, change), {(Check.TICK_LIMITS, 0)}, k


def _rate_limit(name):
    """Horn or platform speed: the bound just below (or above) the fastest stick's peak rate
    over its allowance; every stick that fast is reported."""
    check = Check.HORN_SPEED if name == "horn_speed" else Check.PLATFORM_SPEED
    columns = slice(1, 3) if name == "horn_speed" else slice(0, 1)

    def perturb(plan, past):
        peaks = [
            float(np.max(np.abs(np.diff(s.joints, axis=0)[:, columns] / np.diff(plan.t)[:, None])))
            for s in plan.sticks
        ]
        allowance = 1 + TOL["rate"]
        bound = max(peaks) / allowance * (1 - EPS if past else 1 + EPS)
        fired = {(check, i) for i, peak in enumerate(peaks) if peak > bound * allowance}
        return _limits(plan, **{name: bound}), fired, None

    return perturb


def _fd_loads(robot, plan, index):
    """Each knot's generalised force of stick ``index``'s contact force on (travel, pitch,
    yaw), by central differences of the robot's own forward kinematics (gripper frame)."""
    kin = robot.sticks[index]
    stick = plan.sticks[index]
    r_wg = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()
    force_g = np.einsum("kji,kj->ki", r_wg, stick.contact_force)
    h = 1e-7
    loads = np.zeros((plan.knots, 3))
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        tips = [robot.tip_in_gripper(index, kin.fk(stick.joints + d)) for d in (step, -step)]
        loads[:, j] = np.einsum("ki,ki->k", (tips[0] - tips[1]) / (2 * h), -force_g)
    return loads


def _servo_torque(plan, past, robot):
    peaks = [float(np.max(np.abs(_fd_loads(robot, plan, i)[:, 1:]))) for i in (0, 1)]
    allowance = 1 + TOL["servo_torque"]
    bound = max(peaks) / allowance * (1 - EPS if past else 1 + EPS)
    fired = {(Check.SERVO_TORQUE, i) for i, peak in enumerate(peaks) if peak > bound * allowance}
    return _limits(plan, horn_torque=bound), fired, None


def _platform_force(plan, past, robot):
    peaks = [float(np.max(np.abs(_fd_loads(robot, plan, i)[:, 0]))) for i in (0, 1)]
    bound = max(peaks) - (TOL["force"] * (1 + 10 * EPS) if past else 0.5 * TOL["force"])
    fired = {(Check.PLATFORM_FORCE, i) for i, p in enumerate(peaks) if p - bound > TOL["force"]}
    return _limits(plan, platform_force=bound), fired, None


def _peak_limit(check, field, tol, value):
    """A limit just below (or just above) the peak of ``value(stick)`` over the sticks:
    each stick whose peak passes it by more than ``tol`` is reported."""

    def perturb(plan, past):
        peaks = [float(np.max(value(s))) for s in plan.sticks]
        bound = max(peaks) - (tol * (1 + 10 * EPS) if past else 0.5 * tol)
        fired = {(check, i) for i, peak in enumerate(peaks) if peak - bound > tol}
        where, name = field
        changed = (
            _limits(plan, **{name: bound}) if where == "limits" else _item(plan, **{name: bound})
        )
        return changed, fired, None

    return perturb


def _cone(check, name, tangential):
    """The item's friction coefficient ``name`` set so that the worst active knot's
    ``tangential(stick) - mu f_n`` is just past (or inside) the tolerance."""
    tol = TOL["torque"] if check is Check.TORSION_CONE else TOL["force"]

    def perturb(plan, past):
        target = tol * (1 + 10 * EPS) if past else 0.5 * tol
        margin = plan.limits["friction_margin"]
        mus = []
        for s in plan.sticks:
            fn, active = _normal_forces(s), s.contact_active & (_normal_forces(s) > 0)
            mus.append(np.max((tangential(s)[active] - target) / fn[active]))
        mu = max(mus)
        fired = set()
        for i, s in enumerate(plan.sticks):
            fn = _normal_forces(s)
            excess = np.where(s.contact_active, tangential(s) - mu * fn, 0.0)
            if np.max(excess) > tol:
                fired.add((check, i))
        return _item(plan, **{name: mu * margin}), fired, None

    return perturb


def _tangential_force(s):
    fn = _normal_forces(s)
    return np.linalg.norm(s.contact_force - fn[:, None] * s.contact_normal, axis=1)


def _contact_on_sock(plan, past):
    s = plan.sticks[0]
    k = int(np.argmax(np.linalg.norm(s.contact_force, axis=1)))
    along = s.contact_force[k] / np.linalg.norm(s.contact_force[k])  # no moment about anything
    move = TOL["position"] * (1 + EPS if past else 0.5) * along
    changed = _stick(
        plan,
        0,
        contact_point=_at(s.contact_point, k, s.contact_point[k] + move),
        contact_surface_point=_at(s.contact_surface_point, k, s.contact_surface_point[k] + move),
    )
    return changed, {(Check.CONTACT_ON_SOCK, 0)}, k


def _penetration(plan, past):
    s = plan.sticks[1]
    k = plan.knots - 1
    move = TOL["position"] * (1 + EPS if past else 0.5) * np.array([0.0, 0.0, 1.0])
    surface = _at(s.contact_surface_point, k, s.contact_surface_point[k] + move)
    return _stick(plan, 1, contact_surface_point=surface), {(Check.PENETRATION, 1)}, k


def _sensor_model(plan, past):
    s = plan.sticks[0]
    k = plan.knots // 2
    wrench = s.sensor_wrench.copy()
    wrench[k, 4] += TOL["torque"] * (1 + EPS if past else 0.5)
    return _stick(plan, 0, sensor_wrench=wrench), {(Check.SENSOR_MODEL, 0)}, k


def _couple_in_sensor(plan, index, k, torsion):
    """Stick ``index``'s recorded wrench with a couple ``torsion n`` more on the item at knot
    ``k``: the sensor reads its reaction, ``-torsion n``, a pure couple (sensor frame)."""
    s = plan.sticks[index]
    r_ws = Rotation.from_quat(s.sensor_quaternion[k], scalar_first=True).as_matrix()
    wrench = s.sensor_wrench.copy()
    wrench[k, 3:] += r_ws.T @ (-torsion * s.contact_normal[k])
    return wrench


def _force_while_not_touching(plan, past):
    """A torsion at a knot before the touch; its couple on the item balanced by moving where
    the support pushes (``dp x F = -tau n`` for the support force ``F``, which is vertical
    there), and its reaction in the sensor's record."""
    s = plan.sticks[0]
    k = 1
    assert not s.contact_active[k]
    tau = TOL["force"] * (1 + EPS if past else 0.5)
    torsion = _at(s.contact_torsion, k, tau)
    wrench = _couple_in_sensor(plan, 0, k, tau)
    changed = _stick(plan, 0, contact_torsion=torsion, sensor_wrench=wrench)
    support = plan.support_force[k]
    couple = -tau * s.contact_normal[k]
    points = plan.support_points.copy()
    points[k] += np.cross(support, couple) / (support @ support)
    changed = dataclasses.replace(changed, support_point=points)
    return changed, {(Check.FORCE_NOT_TOUCHING, 0)}, k


def _normal_force(plan, past):
    """Both socks pulling at the touch (zero force until then), the item between them, so
    that the pulls balance (the contacts lie on the line of the normals) and the sensors read
    them. (A pull is outside every friction cone too, but by mu / s times as little, inside
    the cone's tolerance here.)"""
    touch = [int(np.flatnonzero(s.contact_active)[0]) for s in plan.sticks]
    k = max(touch)
    pull = TOL["force"] * (1 + 10 * EPS if past else 0.5)
    changed = plan
    for i, s in enumerate(plan.sticks):
        assert np.allclose(s.contact_force[k], 0.0)
        n = s.contact_normal[k]
        force = _at(s.contact_force, k, -pull * n)
        r_ws = Rotation.from_quat(s.sensor_quaternion[k], scalar_first=True).as_matrix()
        lever = s.tip[k] + plan.geometry["sock_radius"] * n - s.sensor_origin[k]
        wrench = s.sensor_wrench.copy()
        wrench[k, :3] += r_ws.T @ (pull * n)
        wrench[k, 3:] += r_ws.T @ np.cross(lever, pull * n)
        changed = _stick(changed, i, contact_force=force, sensor_wrench=wrench)
    return changed, {(Check.NORMAL_FORCE, 0), (Check.NORMAL_FORCE, 1)}, k


def _sliding_torsion(plan, past):
    """The torsional friction a sliding sock's moment must equal, raised so that the worst
    sliding knot's moment falls short by just past (or inside) the tolerance; the static
    cone only loosens."""
    from hashi_plan.plan.phases import phase_mask

    turning = phase_mask(plan.phases, "turning")
    sliding = [
        turning & s.contact_active
        & (np.abs(np.einsum("ki,ki->k", plan.object_angular_velocity, s.contact_normal)) > 1e-12)
        for s in plan.sticks
    ]  # fmt: skip
    fns = [np.max(_normal_forces(s)[m]) for s, m in zip(plan.sticks, sliding, strict=True)]
    target = TOL["torque"] * (1 + 10 * EPS if past else 0.5)
    raise_by = target / max(fns)
    fired = {
        (Check.SLIDING_TORSION, i) for i, fn in enumerate(fns) if fn * raise_by > TOL["torque"]
    }
    friction = plan.item["torsional_friction"] + raise_by
    return _item(plan, torsional_friction=friction), fired, None


def _support_clearance(plan, past):
    lowest = min(float(np.min(s.tip[:, 2])) for s in plan.sticks)
    floor = plan.limits["support_height"] + plan.geometry["sock_radius"]
    target = 1e-9 * (1 + 10 * EPS) if past else 0.5e-9
    clearance = lowest - floor + target
    fired = {
        (Check.SUPPORT_CLEARANCE, i)
        for i, s in enumerate(plan.sticks)
        if floor + clearance - np.min(s.tip[:, 2]) > 1e-9
    }
    return _limits(plan, support_clearance=clearance), fired, None


def _balanced_support(plan, k, extra):
    """A support force ``extra`` more at knot ``k`` (vertical: no moment about the point below
    the centre, where the support acts), the item accelerating with it, the gripper not."""
    support = plan.support_force.copy()
    support[k] += extra
    acceleration = plan.object_acceleration.copy()
    acceleration[k] += extra / plan.item["mass"]
    return dataclasses.replace(
        plan,
        support_force=support,
        object_acceleration=acceleration,
        base_acceleration=plan.base_accelerations.copy(),
    )


def _support_after_lift(plan, past):
    k = plan.knots - 2
    push = TOL["force"] * (1 + EPS if past else 0.5)
    changed = _balanced_support(plan, k, np.array([0.0, 0.0, push]))
    return changed, {(Check.SUPPORT_AFTER_LIFT, None)}, k


def _support_normal(plan, past):
    """A pull from the support, where it carries nothing (after the lift): a force after the
    lift-off as well, however small."""
    k = plan.knots - 2
    pull = TOL["force"] * (1 + EPS if past else 0.5)
    changed = _balanced_support(plan, k, np.array([0.0, 0.0, -pull]))
    expected = {(Check.SUPPORT_NORMAL, None), (Check.SUPPORT_AFTER_LIFT, None)}
    return changed, expected, k


def _support_cone(plan, past):
    fs = plan.support_force
    target = TOL["force"] * (1 + 10 * EPS if past else 0.5)
    carrying = fs[:, 2] > 0
    mu = np.max((np.linalg.norm(fs[carrying, :2], axis=1) - target) / fs[carrying, 2])
    friction = mu * plan.limits["friction_margin"]
    return _item(plan, support_friction=friction), {(Check.SUPPORT_CONE, None)}, None


def _force_balance(plan, past):
    k = plan.knots // 2
    push = TOL["force"] * (1 + EPS if past else 0.5) / plan.item["mass"]
    acceleration = plan.object_acceleration.copy()
    acceleration[k, 0] += push
    changed = dataclasses.replace(
        plan, object_acceleration=acceleration, base_acceleration=plan.base_accelerations.copy()
    )
    return changed, {(Check.FORCE_BALANCE, None)}, k


def _moment_balance(plan, past):
    """An angular acceleration about one of the item's principal axes at a knot at rest: the
    moment it needs is the principal inertia times it."""
    k = plan.knots // 2
    r_wi = Rotation.from_quat(plan.object_quaternion[k], scalar_first=True).as_matrix()
    torque = TOL["torque"] * (1 + EPS if past else 0.5)
    spin = torque / plan.item["inertia"][0] * r_wi[:, 0]
    alpha = plan.object_angular_acceleration.copy()
    alpha[k] += spin
    changed = dataclasses.replace(plan, object_angular_acceleration=alpha)
    return changed, {(Check.MOMENT_BALANCE, None)}, k


def _container(plan, **changes):
    return _limits(plan, container={**plan.limits["container"], **changes})


def _container_wall(plan, past):
    """The box's inner width just less (or more) than the open socks need: their farthest
    reach along x from its centre, plus the sock and the margin."""
    box, over = plan.limits["container"], np.array([p != "transport" for p in plan.phases])
    needs = [
        float(np.max(np.abs(s.tip[over, 0] - box["centre"][0]))) + plan.geometry["sock_radius"]
        for s in plan.sticks
    ]
    half = max(needs) + box["margin"] + (-1e-6 if past else 1e-6)
    fired = {
        (Check.CONTAINER_WALL, i)
        for i, need in enumerate(needs)
        if need + box["margin"] - half > 1e-9
    }
    return _container(plan, inner=[2 * half, 1.0]), fired, None


def _container_rim(plan, past):
    """A box as wide as a room, its walls just over (or under) the lower pivot less the margin;
    the pivots from the sensors' origins, ``ft_sensor_offset`` above them along the rods."""
    box, over = plan.limits["container"], np.array([p != "transport" for p in plan.phases])
    offset = plan.geometry["ft_sensor_offset"]
    pivots = []
    for s in plan.sticks:
        axis = Rotation.from_quat(s.sensor_quaternion[over], scalar_first=True).as_matrix()[:, :, 2]
        pivots.append(float(np.min(s.sensor_origin[over, 2] + offset * axis[:, 2])))
    rim = min(pivots) - box["margin"] + (1e-6 if past else -1e-6)
    fired = {
        (Check.CONTAINER_RIM, i) for i, z in enumerate(pivots) if rim + box["margin"] - z > 1e-9
    }
    height = rim - plan.limits["support_height"]
    return _container(plan, inner=[1.0, 1.0], height=height), fired, None


def _pivots(plan, s):
    """A stick's pivot centres, ``ft_sensor_offset`` down the rod from its sensor's origin."""
    axis = Rotation.from_quat(s.sensor_quaternion, scalar_first=True).as_matrix()[:, :, 2]
    return s.sensor_origin + plan.geometry["ft_sensor_offset"] * axis


def _rack_slot(plan, past):
    """The slot just narrower (or wider) than the sticks need: the farthest a sock (at the tip)
    or the rod (at the pivot) reaches across it, plus the margin."""
    rack, geo = plan.limits["rack"], plan.geometry
    needs = [
        max(
            float(np.max(np.abs(s.tip[:, 1] - rack["centre"][1]))) + geo["sock_radius"],
            float(np.max(np.abs(_pivots(plan, s)[:, 1] - rack["centre"][1]))) + geo["stick_radius"],
        )
        for s in plan.sticks
    ]
    band = max(needs) + (-1e-6 if past else 1e-6)
    fired = {(Check.RACK_SLOT, i) for i, need in enumerate(needs) if need - band > 1e-9}
    return _limits(plan, rack={**rack, "slot": 2 * (band + rack["margin"])}), fired, None


def _rack_floor(plan, past):
    """The rails just taller (or shorter) than the lowest sock or rod leaves room for."""
    rack, geo = plan.limits["rack"], plan.geometry
    lows = [
        min(
            float(np.min(s.tip[:, 2])) - geo["sock_radius"],
            float(np.min(_pivots(plan, s)[:, 2])) - geo["stick_radius"],
        )
        for s in plan.sticks
    ]
    floor = min(lows) - rack["margin"] + (1e-6 if past else -1e-6)
    fired = {
        (Check.RACK_FLOOR, i) for i, low in enumerate(lows) if floor + rack["margin"] - low > 1e-9
    }
    height = plan.limits["support_height"] - floor
    return _limits(plan, rack={**rack, "height": height}), fired, None


def _sliding_friction(plan, past):
    """The item's support friction believed a little higher than the plan's sliding force: the
    mismatch is the same share of the sliding friction at every moving knot, just past (or
    inside) its tolerance."""
    share = RELATIVE_TOL * (1 + EPS if past else 0.5)
    return (
        _item(plan, support_friction=plan.item["support_friction"] / (1.0 - share)),
        {(Check.SLIDING_FRICTION, None)},
        None,
    )


def _least(check, name, phase):
    """The least normal force ``name`` just above (or below) the least active one where
    ``phase`` holds."""
    from hashi_plan.plan.phases import phase_mask

    def perturb(plan, past):
        where = phase_mask(plan.phases, phase)
        leasts = [float(np.min(_normal_forces(s)[where & s.contact_active])) for s in plan.sticks]
        bound = min(leasts) + (TOL["force"] * (1 + 10 * EPS) if past else 0.5 * TOL["force"])
        fired = {(check, i) for i, least in enumerate(leasts) if bound - least > TOL["force"]}
        return _limits(plan, **{name: bound}), fired, None

    return perturb


def _torsion(s):
    return np.abs(s.contact_torsion)


CASES = {
    "base at rest": ("roll", _base_at_rest),
    "common spin": ("roll", _common_spin),
    "item path": ("grasp", _item_path),
    "item turn": ("grasp", _item_turn),
    "joint range": ("grasp", _joint_range),
    "horn loops": ("grasp", _linkage),
    "tip kinematics": ("grasp", _tip_kinematics),
    "ticks": ("grasp", _ticks),
    "tick limits": ("grasp", _tick_limits),
    "horn speed": ("grasp", _rate_limit("horn_speed")),
    "platform speed": ("grasp", _rate_limit("platform_speed")),
    "servo torque": ("grasp", _servo_torque),
    "platform force": ("grasp", _platform_force),
    "force while not touching": ("grasp", _force_while_not_touching),
    "contact point on the sock": ("grasp", _contact_on_sock),
    "penetration": ("grasp", _penetration),
    "normal force": ("grasp", _normal_force),
    "least squeeze": ("grasp", _least(Check.LEAST_SQUEEZE, "min_squeeze", "held_up")),
    "least normal force": ("roll", _least(Check.LEAST_NORMAL_FORCE, "min_normal_force", "rolling")),
    "friction cone": ("grasp", _cone(Check.FRICTION_CONE, "friction", _tangential_force)),
    "torsion cone": ("grasp", _cone(Check.TORSION_CONE, "torsional_friction", _torsion)),
    "sliding torsion": ("flip", _sliding_torsion),
    "damage force": (
        "grasp",
        _peak_limit(Check.DAMAGE_FORCE, ("item", "damage_force"), TOL["force"], _normal_forces),
    ),
    "sensor model": ("grasp", _sensor_model),
    "sensor force": (
        "grasp",
        _peak_limit(
            Check.SENSOR_FORCE,
            ("limits", "sensor_force"),
            1e-9,
            lambda s: np.abs(s.sensor_wrench[:, :3]),
        ),
    ),
    "sensor torque": (
        "grasp",
        _peak_limit(
            Check.SENSOR_TORQUE,
            ("limits", "sensor_torque"),
            1e-9,
            lambda s: np.abs(s.sensor_wrench[:, 3:]),
        ),
    ),
    "support clearance": ("grasp", _support_clearance),
    "support after lift": ("grasp", _support_after_lift),
    "support normal force": ("grasp", _support_normal),
    "support cone": ("grasp", _support_cone),
    "force balance": ("grasp", _force_balance),
    "moment balance": ("grasp", _moment_balance),
    "container wall": ("container", _container_wall),
    "container rim": ("container", _container_rim),
    "sliding friction": ("push", _sliding_friction),
    "rack slot": ("rack", _rack_slot),
    "rack floor": ("rack", _rack_floor),
}
#: The cases that need the robot (finite differences of its kinematics).
NEEDS_ROBOT = {"servo torque", "platform force"}


@pytest.mark.parametrize("name", list(CASES))
def test_each_check_fires_just_past_its_tolerance_and_not_inside(plans, paper_robot, name):
    fixture, case = CASES[name]
    perturb = (lambda p, past: case(p, past, paper_robot)) if name in NEEDS_ROBOT else case
    plan = plans[fixture]
    assert check_plan(plan) == []
    past, expected, knot = perturb(plan, True)
    assert expected  # the case reaches its check
    findings = check_plan(past)
    assert {(f.check, f.stick) for f in findings} == expected, [str(f) for f in findings]
    if knot is not None:
        assert {f.knot for f in findings} == {knot}
    inside, _, _ = perturb(plan, False)
    assert check_plan(inside) == []


@pytest.mark.parametrize("fixture", ["grasp", "roll", "flip"])
@pytest.mark.parametrize("scale", [0.1, 2.0])
def test_a_plan_on_a_scaled_time_grid_is_refused(plans, fixture, scale):
    """The item's recorded velocities belong to the time grid: the same plan with its times
    scaled by s (a tenth, twice) drifts from where they carry the item by |1 - s| of its
    displacement from the start (the increments scale by s, their curvature term by s^2),
    several times the tolerance for every plan."""
    plan = plans[fixture]
    scaled = dataclasses.replace(plan, t=plan.t * scale)
    findings = [f for f in check_plan(scaled) if f.check is Check.ITEM_PATH]
    travel = np.linalg.norm(plan.object_position - plan.object_position[0], axis=1)
    assert len(findings) == 1
    assert findings[0].excess == pytest.approx(abs(1 - scale) * np.max(travel), rel=0.02)
    assert findings[0].excess > 5 * PATH_TOL
