"""Re-check every constraint of a plan from the plan file alone, in NumPy.

This is the independent twin of the CasADi problem: it rebuilds the closed-form kinematics and
the tick conversion from the file's ``geometry`` block, and recomputes the physics from the
stored trajectories (world frame):

- kinematics: ``FK(joints)`` mapped through ``pivot_in_gripper`` and the base pose is ``tip``
  (at every knot whose joints are in range and whose horn loops close; the others are
  reported, and every other check still runs); ticks are the rounded joint values and lie
  within the tick limits;
- the time grid: the item's recorded path keeps where its recorded velocity and acceleration
  carry it from the first knot, and so does its orientation with its angular velocity and
  acceleration (:func:`drift`); a plan whose times were scaled fails it;
- joint ranges, servo and platform speeds (finite differences), servo torques and the
  platform's force (``tau = J^T (-f)`` through the closed-form Jacobian);
- contact: inactive contacts carry no force; while a grasp holds the item up each active one
  presses with at least ``limits["min_squeeze"]``, and while rolling or turning over with at
  least ``limits["min_normal_force"]``; on active ones the commanded tip, bent back by the rod
  (``f_n / tip_stiffness``), touches the contact point, which is the surface point dented by
  ``f_n / contact_stiffness``; friction cones with margin; damage force;
- torsion: within the static soft-finger cone, or, where a flip spins the item against the
  sock, the sliding friction moment :math:`-\\mu_t f_n\\,\\mathrm{sign}(\\omega\\cdot n)`;
- support: a cone while it carries the item, zero from the lift on, acting at
  ``support_point``; where the item slides on it (a push), its sliding friction;
- item Newton-Euler: ``m (a - g) = sum f`` and
  ``sum (p - c) x f + tau n = I_w alpha + omega x I_w omega``;
- sensor wrench: recomputed from the contact force, the sensor pose and the rod's apparent
  weight (gravity minus the item's acceleration, as the planner models it), and within limits;
- in-hand spin: while rolling, the rods' common spin about the line through the contacts,
  relative to the item, within ``limits["max_drill_rate"]`` over every interval;
- the sticks apart: the socks' spheres, and the rods (from the sensor to the tip) by twice
  their radius;
- clearance: tip spheres above the support; the rod's axis at ``limits["shaft_heights"]``
  above the tip while rolling or flipping (with a contact), and at
  ``limits["grasp_shaft_heights"]`` through a grasp and its reversal, at least the shaft's
  radius, less the dent and the rod's bending there (``f_n / contact_stiffness + f_n /
  tip_stiffness`` times the cantilever's profile), from the item (its exact signed distance).
  The grasp's own rows keep those points beyond a plane along the grasp line, which implies
  this. In a container (``limits["container"]``), until the transport: the socks and the rods
  where they cross the rim's plane inside its walls, the pivots over its rim, by its margin; on
  a rack (``limits["rack"]``), at every knot, the socks and the pivots inside its slot and over
  its floor (the tips then down to the floor, not the support).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.container import Container, wall_margins
from hashi_plan.errors import LimitError, LinkageGeometryError
from hashi_plan.items import signed_distance
from hashi_plan.kinematics.horn import Horn
from hashi_plan.kinematics.stick import StickKinematics
from hashi_plan.plan.phases import phase_mask
from hashi_plan.plan.schema import Plan
from hashi_plan.rack import Rack, rack_margins
from hashi_plan.robot.geometry import rod_bend_profile

#: Tolerances of the re-check: positions [m], forces [N], torques [N m], and relative slack on
#: rates and servo torques, which the file only gives through finite differences and the
#: tip-point Jacobian.
TOL = {"position": 1e-6, "force": 1e-6, "torque": 1e-7, "rate": 0.03, "servo_torque": 0.05}


class Check(StrEnum):
    """Every constraint :func:`check_plan` re-checks (the value: how a finding names it)."""

    BASE_AT_REST = "base at rest while rolling"
    COMMON_SPIN = "rods' common spin"
    ITEM_PATH = "item path against its velocity"
    ITEM_TURN = "item turn against its angular velocity"
    JOINT_RANGE = "joint range"
    LINKAGE = "horn loops closed"
    TIP_KINEMATICS = "kinematics (tip)"
    TICKS = "ticks"
    TICK_LIMITS = "tick limits"
    HORN_SPEED = "horn speed"
    PLATFORM_SPEED = "platform speed"
    SERVO_TORQUE = "servo torque"
    PLATFORM_FORCE = "platform force"
    FORCE_NOT_TOUCHING = "force while not touching"
    CONTACT_ON_SOCK = "contact point on the sock"
    PENETRATION = "contact penetration"
    NORMAL_FORCE = "normal force >= 0"
    LEAST_SQUEEZE = "least squeeze off the support"
    LEAST_NORMAL_FORCE = "least normal force in hand"
    FRICTION_CONE = "friction cone"
    TORSION_CONE = "torsional friction"
    SLIDING_TORSION = "sliding torsion"
    DAMAGE_FORCE = "damage force"
    SENSOR_MODEL = "sensor wrench model"
    SENSOR_FORCE = "sensor force limit"
    SENSOR_TORQUE = "sensor torque limit"
    SHAFT_CLEARANCE = "shaft clearance"
    CONTAINER_WALL = "container wall clearance"
    CONTAINER_RIM = "container rim clearance"
    RACK_SLOT = "rack slot clearance"
    RACK_FLOOR = "rack floor clearance"
    SUPPORT_CLEARANCE = "support clearance"
    SOCKS_APART = "socks apart"
    RODS_APART = "rods apart"
    SUPPORT_AFTER_LIFT = "support force after lift-off"
    SUPPORT_NORMAL = "support normal force >= 0"
    SUPPORT_CONE = "support friction cone"
    SLIDING_FRICTION = "sliding friction on the support"
    FORCE_BALANCE = "item force balance"
    MOMENT_BALANCE = "item moment balance"


@dataclass(frozen=True)
class Finding:
    """One violated constraint, where it is exceeded most.

    Attributes:
        check: which constraint.
        stick: the stick it concerns, or ``None`` (the item, the support, both sticks).
        knot: the knot where it is exceeded most; time: that knot's time [s].
        excess: how far past its limit it is there, in the check's unit (m, N, N m, rad,
            rad/s, ticks; for a rate or a servo torque, past the limit and its allowance; for
            the horn loops, how many knots have none).
        tolerance: how far past its limit the check lets a value go (same unit).
        detail: what tells one finding of a check from another (a shaft point's height, a
            servo's role, a joint), or why a pose has no kinematics.
    """

    check: Check
    stick: int | None
    knot: int
    time: float
    excess: float
    tolerance: float
    detail: str = ""

    def __str__(self) -> str:
        where = "" if self.stick is None else f"stick {self.stick} "
        detail = f" ({self.detail})" if self.detail else ""
        return (
            f"{where}{self.check.value}{detail} exceeded by {self.excess:.3g} "
            f"at t = {self.time:.3f} s"
        )


def stick_kinematics_from_plan(plan: Plan, stick: int) -> StickKinematics:
    """The closed-form kinematics of a stick, rebuilt from the plan's geometry block."""
    g = plan.geometry["sticks"][stick]
    horns = {}
    for name, h in g["horns"].items():
        horns[name] = Horn(
            name=name,
            axis_point=tuple(h["axis_point"]),
            axis=tuple(h["axis"]),
            zero_dir=tuple(h["zero_dir"]),
            length=h["length"],
            lever=h["lever"],
            linkage=h["linkage"],
            branch=h["branch"],
            limits=tuple(h["limits"]),
        )
    return StickKinematics(
        stick_length=plan.geometry["l_c"],
        travel_limits=tuple(g["travel_limits"]),
        pitch=horns["pitch"],
        yaw=horns["yaw"],
        branch=g["branch"],
    )


class _Findings:
    """The findings of one re-check, collected as the checks run."""

    def __init__(self, plan: Plan) -> None:
        self.t = plan.t
        self.found: list[Finding] = []

    def report(
        self, check: Check, excess, tol: float, stick: int | None = None, detail: str = ""
    ) -> None:
        """Report ``check`` where ``excess`` (per knot or interval, first axis) passes ``tol``."""
        excess = np.asarray(excess, dtype=float)
        if excess.size and np.max(excess) > tol:
            k = int(np.unravel_index(np.argmax(excess), excess.shape)[0])
            worst = float(np.max(excess))
            self.found.append(Finding(check, stick, k, float(self.t[k]), worst, tol, detail))


@dataclass(frozen=True)
class _Context:
    """What the checks of one plan share, computed once."""

    lim: dict
    item: dict
    geo: dict
    r_wg: np.ndarray  # gripper to world, per knot
    r_wi: np.ndarray  # item to world, per knot
    g_eff: np.ndarray  # the item's apparent gravity, world
    rod_g: np.ndarray  # the rods' apparent gravity (the gripper's), world
    mu: float
    mu_t: float
    mu_s: float
    dt: np.ndarray
    held_up: np.ndarray  # where a grasp holds the item up (its least squeeze applies)
    strokes: np.ndarray  # rolling
    flipping: np.ndarray  # turning over
    shaft_sets: tuple  # (heights, where, only while touching)


def _context(plan: Plan) -> _Context:
    lim, item = plan.limits, plan.item
    gravity = np.asarray(lim["gravity"])
    return _Context(
        lim=lim,
        item=item,
        geo=plan.geometry,
        r_wg=_rotations(plan.base_quaternion),
        r_wi=_rotations(plan.object_quaternion),
        g_eff=gravity - plan.object_acceleration,
        # the gripper's (Plan.base_accelerations: the file's, or the item's while it moves
        # with the gripper, zero while it moves in a gripper at rest)
        rod_g=gravity - plan.base_accelerations,
        mu=item["friction"] / lim["friction_margin"],
        mu_t=item["torsional_friction"] / lim["friction_margin"],
        mu_s=item["support_friction"] / lim["friction_margin"],
        dt=np.diff(plan.t),
        held_up=phase_mask(plan.phases, "held_up"),
        strokes=phase_mask(plan.phases, "rolling"),
        flipping=phase_mask(plan.phases, "turning"),
        # the shaft points and where they apply: the roll's and the flip's while a contact
        # holds the item, the grasp's (and its reversal's) at every knot; plans written
        # before a set was recorded have none of it
        shaft_sets=(
            (lim.get("shaft_heights") or (), phase_mask(plan.phases, "in_hand"), True),
            (lim.get("grasp_shaft_heights") or (), phase_mask(plan.phases, "grasp_line"), False),
        ),
    )


def check_plan(plan: Plan) -> list[Finding]:
    """All violated constraints of ``plan`` (empty: the plan is sound), each where it is
    exceeded most; ``str(finding)`` reads as a line."""
    found = _Findings(plan)
    ctx = _context(plan)
    _check_motion(plan, ctx, found)
    c = plan.object_position
    total_force = plan.support_force.copy()
    total_moment = np.cross(plan.support_points - c, plan.support_force)
    for index, stick in enumerate(plan.sticks):
        _check_stick_hardware(plan, ctx, found, index)
        fn = _check_contact(plan, ctx, found, index)
        _check_sensor(plan, ctx, found, index)
        _check_shafts(plan, ctx, found, index, fn)
        _check_container(plan, ctx, found, index)
        _check_rack(plan, ctx, found, index)
        floor = ctx.lim["support_height"]
        if "rack" in ctx.lim:  # the sticks may pass under the item, down to the rack's floor
            floor = Rack.from_record(ctx.lim["rack"]).floor(floor)
        lowest = floor + ctx.geo["sock_radius"] + ctx.lim["support_clearance"]
        found.report(Check.SUPPORT_CLEARANCE, lowest - stick.tip[:, 2], 1e-9, index)
        f, n = stick.contact_force, stick.contact_normal
        total_force = total_force + f
        total_moment = (
            total_moment + np.cross(stick.contact_point - c, f) + stick.contact_torsion[:, None] * n
        )
    _check_apart(plan, ctx, found)
    _check_support(plan, ctx, found)
    # item Newton-Euler
    found.report(
        Check.FORCE_BALANCE,
        np.linalg.norm(total_force + ctx.item["mass"] * ctx.g_eff, axis=1),
        TOL["force"],
    )
    inertia_w = np.einsum("kij,j,klj->kil", ctx.r_wi, np.asarray(ctx.item["inertia"]), ctx.r_wi)
    w, a = plan.object_angular_velocity, plan.object_angular_acceleration
    euler = np.einsum("kij,kj->ki", inertia_w, a) + np.cross(
        w, np.einsum("kij,kj->ki", inertia_w, w)
    )
    found.report(Check.MOMENT_BALANCE, np.linalg.norm(total_moment - euler, axis=1), TOL["torque"])
    return found.found


#: How far the item's recorded path may drift from its recorded velocity and acceleration,
#: integrated from the first knot [m], and its orientation from its angular velocity and
#: acceleration [rad] (:func:`drift`). The planners' analytic paths (the arm's segments, a
#: prescribed turn) keep within 3e-6 m and 7e-5 rad (a transport with the rotation trials, a
#: flip); a roll's centre, whose velocity and acceleration are central differences of its
#: solved path, within about a knot's step (the small shrimp's 30 degrees about y: 0.6 mm;
#: a stroke's centre may move up to 5 mm a knot). A plan whose times were scaled by a factor
#: ``s`` drifts by ``|1 - s|`` of every motion: a grasp's 3 cm lift by 2.7 cm at ``s = 0.1``.
PATH_TOL = 5e-3
TURN_TOL = 1e-2


def increments(t: np.ndarray, rate: np.ndarray, accel: np.ndarray) -> np.ndarray:
    r"""What each interval's step is from the rates at its ends, by cubic Hermite quadrature:
    :math:`\tfrac{\Delta t}{2}(v_0 + v_1) + \tfrac{\Delta t^2}{12}(a_0 - a_1)`, exact for a
    quintic path (a minimum-jerk segment), ``(K - 1, 3)``."""
    dt = np.diff(t)[:, None]
    return 0.5 * (rate[1:] + rate[:-1]) * dt + (accel[:-1] - accel[1:]) * dt**2 / 12


def drift(plan: Plan, r_wi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far the item's recorded position [m] and orientation [rad] at each knot lie from
    where its recorded velocities and accelerations carry it from the first knot
    (:func:`increments`, the turns composed in order)."""
    steps = increments(plan.t, plan.object_velocity, plan.object_acceleration)
    carried = plan.object_position[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(steps, 0)])
    position = np.linalg.norm(plan.object_position - carried, axis=1)
    turns = Rotation.from_rotvec(
        increments(plan.t, plan.object_angular_velocity, plan.object_angular_acceleration)
    )
    reached = [Rotation.from_matrix(r_wi[0])]
    for turn in turns:
        reached.append(turn * reached[-1])
    recorded = Rotation.from_matrix(r_wi)
    orientation = (recorded * Rotation.concatenate(reached).inv()).magnitude()
    return position, orientation


def _check_motion(plan: Plan, ctx: _Context, found: _Findings) -> None:
    """The base at rest while rolling, the rods' common spin, and the item's recorded motion
    against the time grid."""
    strokes = ctx.strokes
    if np.any(strokes) and plan.base_acceleration is None:
        first = plan.base_position[np.flatnonzero(strokes)[0]]
        moved = np.linalg.norm(plan.base_position - first, axis=1)
        found.report(Check.BASE_AT_REST, np.where(strokes, moved, 0.0), TOL["position"])
    if np.any(strokes) and "max_drill_rate" in ctx.lim:
        found.report(Check.COMMON_SPIN, common_spin(plan) - ctx.lim["max_drill_rate"], 1e-6)
    position, orientation = drift(plan, ctx.r_wi)
    found.report(Check.ITEM_PATH, position, PATH_TOL)
    found.report(Check.ITEM_TURN, orientation, TURN_TOL)


def _kinematics(kin: StickKinematics, q: np.ndarray):
    """The tip ``(K, 3)`` and its Jacobian ``(K, 3, 3)`` at every knot that has them (NaN at the
    others), and the knots whose joints are in range but whose horn loops do not close, with
    why (``{knot: reason}``; a joint out of range is the joint-range check's)."""
    try:
        return kin.fk(q), kin.jacobian(q), {}
    except LimitError:
        pass
    tip, jac = np.full((len(q), 3), np.nan), np.full((len(q), 3, 3), np.nan)
    unclosed = {}
    for k, joints in enumerate(q):  # the rare plan with a bad knot: find which, knot by knot
        try:
            tip[k], jac[k] = kin.fk(joints), kin.jacobian(joints)
        except LinkageGeometryError as err:
            unclosed[k] = str(err)
        except LimitError:
            pass
    return tip, jac, unclosed


def _check_stick_hardware(plan: Plan, ctx: _Context, found: _Findings, index: int) -> None:
    """A stick's kinematics, ticks, joint ranges, servo and platform speeds and loads."""
    stick, lim = plan.sticks[index], ctx.lim
    kin = stick_kinematics_from_plan(plan, index)
    geom = ctx.geo["sticks"][index]
    q = stick.joints
    ranges = [kin.travel_limits, kin.pitch.limits, kin.yaw.limits]
    for column, (role, (lo, hi)) in enumerate(zip(("travel", "pitch", "yaw"), ranges, strict=True)):
        beyond = np.maximum(lo - q[:, column], q[:, column] - hi)
        found.report(Check.JOINT_RANGE, beyond, 1e-9, index, role)
    tip_mount, jac, reasons = _kinematics(kin, q)
    in_range = np.all(
        [(q[:, j] >= lo - 1e-9) & (q[:, j] <= hi + 1e-9) for j, (lo, hi) in enumerate(ranges)],
        axis=0,
    )
    unclosed = [k for k in reasons if in_range[k]]  # in range, yet the loops do not close
    if unclosed:
        k = unclosed[0]
        found.found.append(Finding(Check.LINKAGE, index, k, float(plan.t[k]), 1.0, 0.0, reasons[k]))
    pivot = np.asarray(geom["pivot_in_gripper"])
    tip_g = tip_mount @ pivot[:3, :3].T + pivot[:3, 3]
    tip_w = np.einsum("kij,kj->ki", ctx.r_wg, tip_g) + plan.base_position
    off = np.nan_to_num(np.linalg.norm(tip_w - stick.tip, axis=1), nan=0.0)
    found.report(Check.TIP_KINEMATICS, off, TOL["position"], index)
    for column, role in enumerate(("linear", "pitch", "yaw")):
        s = geom["servos"][role]
        ticks = np.rint(s["zero"] + s["sign"] * s["ticks_per_unit"] * q[:, column])
        found.report(Check.TICKS, np.abs(ticks - stick.ticks[:, column]), 0.0, index, role)
        found.report(
            Check.TICK_LIMITS,
            np.maximum(s["tick_min"] - ticks, ticks - s["tick_max"]),
            0.0,
            index,
            role,
        )
    rates = np.diff(q, axis=0) / ctx.dt[:, None]
    found.report(
        Check.HORN_SPEED,
        np.abs(rates[:, 1:]) - lim["horn_speed"] * (1 + TOL["rate"]),
        0.0,
        index,
    )
    found.report(
        Check.PLATFORM_SPEED,
        np.abs(rates[:, 0]) - lim["platform_speed"] * (1 + TOL["rate"]),
        0.0,
        index,
    )
    # servo torques: tau = J^T (-f) with the force in the pivot frame
    r_gp = pivot[:3, :3]
    force_g = np.einsum("kji,kj->ki", ctx.r_wg, stick.contact_force)
    f_mount = np.einsum("ji,kj->ki", r_gp, force_g)
    torque = np.nan_to_num(np.einsum("kij,ki->kj", jac, -f_mount), nan=0.0)
    found.report(
        Check.SERVO_TORQUE,
        np.abs(torque[:, 1:]) - lim["horn_torque"] * (1 + TOL["servo_torque"]),
        0.0,
        index,
    )
    # the leadscrew's load: the contact force along the platform's travel (exact: the
    # torsion has no part in it)
    found.report(
        Check.PLATFORM_FORCE, np.abs(torque[:, 0]) - lim["platform_force"], TOL["force"], index
    )


def _check_contact(plan: Plan, ctx: _Context, found: _Findings, index: int) -> np.ndarray:
    """A contact's geometry, squeeze, friction and torsion; returns its normal force [N]."""
    stick, lim, item, geo = plan.sticks[index], ctx.lim, ctx.item, ctx.geo
    f, n = stick.contact_force, stick.contact_normal
    fn = np.einsum("ki,ki->k", f, n)
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    active = stick.contact_active
    idle = np.linalg.norm(f, axis=1) + np.abs(stick.contact_torsion)
    found.report(Check.FORCE_NOT_TOUCHING, np.where(active, 0.0, idle), TOL["force"], index)
    # the commanded tip, bent back by the rod, touches the dented item at the contact point
    bend = (fn / geo["tip_stiffness"])[:, None] * n
    on_sock = stick.tip + geo["sock_radius"] * n - bend
    off_sock = np.linalg.norm(stick.contact_point - on_sock, axis=1)
    found.report(Check.CONTACT_ON_SOCK, np.where(active, off_sock, 0.0), TOL["position"], index)
    pushed = stick.contact_surface_point + (fn / item["contact_stiffness"])[:, None] * n
    dent = np.linalg.norm(stick.contact_point - pushed, axis=1)
    found.report(Check.PENETRATION, np.where(active, dent, 0.0), TOL["position"], index)
    found.report(Check.NORMAL_FORCE, np.where(active, -fn, 0.0), TOL["force"], index)
    if "min_squeeze" in lim:  # plans written before it was recorded: not held to it
        held = ctx.held_up & active
        squeeze = np.where(held, lim["min_squeeze"] - fn, 0.0)
        found.report(Check.LEAST_SQUEEZE, squeeze, TOL["force"], index)
    if "min_normal_force" in lim:  # likewise, the roll's or the flip's
        in_hand = (ctx.strokes | ctx.flipping) & active
        least = np.where(in_hand, lim["min_normal_force"] - fn, 0.0)
        found.report(Check.LEAST_NORMAL_FORCE, least, TOL["force"], index)
    cone = np.where(active, ft - ctx.mu * fn, 0.0)
    found.report(Check.FRICTION_CONE, cone, TOL["force"], index)
    # a sock the item spins against slides in torsion: the moment is the sliding
    # friction's, against the spin; otherwise within the static cone (with margin)
    spin = np.einsum("ki,ki->k", plan.object_angular_velocity, n)
    sliding = active & ctx.flipping & (np.abs(spin) > 1e-12)
    kinetic = -np.sign(spin) * item["torsional_friction"] * fn
    static = np.where(active & ~sliding, np.abs(stick.contact_torsion) - ctx.mu_t * fn, 0.0)
    found.report(Check.TORSION_CONE, static, TOL["torque"], index)
    slide = np.where(sliding, np.abs(stick.contact_torsion - kinetic), 0.0)
    found.report(Check.SLIDING_TORSION, slide, TOL["torque"], index)
    found.report(Check.DAMAGE_FORCE, fn - item["damage_force"], TOL["force"], index)
    return fn


def _check_sensor(plan: Plan, ctx: _Context, found: _Findings, index: int) -> None:
    """The sensor wrench recomputed from the contact and the rod's weight, and its limits."""
    stick, geo, lim = plan.sticks[index], ctx.geo, ctx.lim
    f, n = stick.contact_force, stick.contact_normal
    r_ws = _rotations(stick.sensor_quaternion)
    axis = r_ws[:, :, 2]
    origin = stick.sensor_origin
    rod_point = origin + (geo["ft_sensor_offset"] + geo["rod_centre"]) * axis
    weight = geo["rod_mass"] * ctx.rod_g
    force = -f + weight
    lever = stick.tip + geo["sock_radius"] * n - origin  # rod lever arms taken undeflected
    torque = (
        np.cross(lever, -f)
        - stick.contact_torsion[:, None] * n
        + np.cross(rod_point - origin, weight)
    )
    wrench = np.concatenate(
        [np.einsum("kji,kj->ki", r_ws, force), np.einsum("kji,kj->ki", r_ws, torque)], axis=1
    )
    found.report(Check.SENSOR_MODEL, np.abs(wrench - stick.sensor_wrench), TOL["torque"], index)
    force_excess = np.abs(wrench[:, :3]) - lim["sensor_force"]
    found.report(Check.SENSOR_FORCE, force_excess, 1e-9, index)
    torque_excess = np.abs(wrench[:, 3:]) - lim["sensor_torque"]
    found.report(Check.SENSOR_TORQUE, torque_excess, 1e-9, index)


def _check_shafts(plan: Plan, ctx: _Context, found: _Findings, index: int, fn) -> None:
    """The points above the tip on the rod's axis keep clear of the item by the shaft's
    radius, less the item's dent and the rod's bending there (the item's exact distance)."""
    stick, item, geo = plan.sticks[index], ctx.item, ctx.geo
    axis = _rotations(stick.sensor_quaternion)[:, :, 2]
    half_extents = 0.5 * np.asarray(item["dimensions"], dtype=float)
    active = stick.contact_active
    for heights, phases, touching in ctx.shaft_sets:
        at = np.flatnonzero(phases & active if touching else phases)
        for height in heights if at.size else ():
            shaft = stick.tip[at] - height * axis[at] - plan.object_position[at]
            shaft_item = np.einsum("kji,kj->ki", ctx.r_wi[at], shaft)
            gap = signed_distance(item["shape"], half_extents, item.get("axis", "z"), shaft_item)
            profile = rod_bend_profile(height, geo["l_c"] + geo["ft_sensor_offset"])
            dent = fn[at] / item["contact_stiffness"]
            allowance = dent + fn[at] / geo["tip_stiffness"] * profile
            excess = np.zeros(len(plan.t))
            excess[at] = geo["stick_radius"] - allowance - gap
            detail = f"{height * 1e3:.1f} mm above the tip"
            found.report(Check.SHAFT_CLEARANCE, excess, TOL["position"], index, detail)


def _check_container(plan: Plan, ctx: _Context, found: _Findings, index: int) -> None:
    """A container's walls and rim kept clear (``limits.container``), until the transport:
    the sock and the rod where it crosses the rim's plane inside the walls by the margin, the
    pivot over the rim by it (:func:`~hashi_plan.container.wall_margins`)."""
    record = ctx.lim.get("container")
    if record is None:
        return
    box = Container.from_record(record)
    over = np.array([phase != "transport" for phase in plan.phases])
    stick = plan.sticks[index]
    margins = wall_margins(
        box,
        stick.tip[over],
        _rotations(stick.sensor_quaternion)[over][:, :, 2],
        rim=box.rim(ctx.lim["support_height"]),
        sock_radius=ctx.geo["sock_radius"],
        stick_radius=ctx.geo["stick_radius"],
        stick_length=ctx.geo["l_c"],
    )
    knots = np.flatnonzero(over)
    for part in ("sock", "rod"):
        excess = np.full((len(plan.t), 2), -np.inf)
        excess[knots] = -margins[part]
        found.report(Check.CONTAINER_WALL, excess, 1e-9, index, part)
    excess = np.full(len(plan.t), -np.inf)
    excess[knots] = -margins["pivot"]
    found.report(Check.CONTAINER_RIM, excess, 1e-9, index, "pivot")


def _check_rack(plan: Plan, ctx: _Context, found: _Findings, index: int) -> None:
    """A rack's rails and floor kept clear (``limits.rack``), at every knot: the sock at the
    tip and the rod at the pivot inside the slot, both over the floor, by the margin
    (:func:`~hashi_plan.rack.rack_margins`). The pivot is ``ft_sensor_offset`` below the
    sensor's origin along the rod."""
    record = ctx.lim.get("rack")
    if record is None:
        return
    stick = plan.sticks[index]
    axis = _rotations(stick.sensor_quaternion)[:, :, 2]
    margins = rack_margins(
        Rack.from_record(record),
        stick.tip,
        stick.sensor_origin + ctx.geo["ft_sensor_offset"] * axis,
        support_height=ctx.lim["support_height"],
        sock_radius=ctx.geo["sock_radius"],
        stick_radius=ctx.geo["stick_radius"],
    )
    found.report(Check.RACK_SLOT, -margins["sock"], 1e-9, index, "sock")
    found.report(Check.RACK_SLOT, -margins["rod"], 1e-9, index, "rod at the pivot")
    found.report(Check.RACK_FLOOR, -margins["floor"], 1e-9, index)


def _check_apart(plan: Plan, ctx: _Context, found: _Findings) -> None:
    """The socks (spheres) and the rods below the sensors (cylinders) apart."""
    s0, s1 = plan.sticks
    socks = 2 * ctx.geo["sock_radius"] - np.linalg.norm(s1.tip - s0.tip, axis=1)
    found.report(Check.SOCKS_APART, socks, TOL["position"])
    rods = segment_distance(s0.sensor_origin, s0.tip, s1.sensor_origin, s1.tip)
    found.report(Check.RODS_APART, 2 * ctx.geo["stick_radius"] - rods, TOL["position"])


def _check_support(plan: Plan, ctx: _Context, found: _Findings) -> None:
    """The support: nothing from the lift on, pushing up, within its friction cone (with the
    margin); where the item slides on it, its friction the sliding one, the item's support
    friction times the normal force against the item's velocity (within the cone without the
    margin where the item is at rest)."""
    fs = plan.support_force
    lifted = phase_mask(plan.phases, "lifted")
    after = np.where(lifted, np.linalg.norm(fs, axis=1), 0.0)
    found.report(Check.SUPPORT_AFTER_LIFT, after, TOL["force"])
    found.report(Check.SUPPORT_NORMAL, -fs[:, 2], TOL["force"])
    sliding = phase_mask(plan.phases, "sliding")
    mu_s = ctx.item["support_friction"]
    cone = np.linalg.norm(fs[:, :2], axis=1) - np.where(sliding, mu_s, ctx.mu_s) * fs[:, 2]
    found.report(Check.SUPPORT_CONE, cone, TOL["force"])
    speed = np.linalg.norm(plan.object_velocity[:, :2], axis=1)
    moving = sliding & (speed > 1e-9)
    along = plan.object_velocity[:, :2] / np.where(speed > 1e-9, speed, 1.0)[:, None]
    kinetic = fs[:, :2] + mu_s * fs[:, 2:3] * along
    found.report(
        Check.SLIDING_FRICTION, np.where(moving, np.linalg.norm(kinetic, axis=1), 0.0), TOL["force"]
    )


def common_spin(plan: Plan) -> np.ndarray:
    """The rods' common spin relative to the item over each interval that ends in a roll
    knot, at the interval's start [rad/s]: half the difference of each rod's spin relative to
    the item about its contact's mean inward normal, every turn the axial vector of the skew
    part of the rotation from knot to knot, as the roll's row has it
    (:func:`hashi_plan.primitives.roll.template.common_spin`)."""
    item = _rotations(plan.object_quaternion)
    rods = [_rotations(s.sensor_quaternion) for s in plan.sticks]
    spin = np.zeros(len(plan.t))
    rolling = phase_mask(plan.phases, "rolling")
    for b in range(1, len(plan.t)):
        if not rolling[b]:
            continue
        a, dt = b - 1, plan.t[b] - plan.t[b - 1]
        turn = _vee(item[b] @ item[a].T) / dt
        drills = []
        for rod, stick in zip(rods, plan.sticks, strict=True):
            normal = stick.contact_normal[a] + stick.contact_normal[b]
            drills.append((_vee(rod[b] @ rod[a].T) / dt - turn) @ normal / np.linalg.norm(normal))
        spin[a] = abs(0.5 * (drills[0] - drills[1]))
    return spin


def _rotations(quaternions_wxyz: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(quaternions_wxyz, scalar_first=True).as_matrix()


def _vee(m: np.ndarray) -> np.ndarray:
    """The axial vector of the skew part of a 3x3 matrix."""
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Least distance between the segments ``p0``-``p1`` and ``q0``-``q1``, row by row
    ``(K, 3) -> (K,)`` [m]; neither segment may be a point.

    The closest points ``p0 + s (p1 - p0)`` and ``q0 + t (q1 - q0)``: ``s`` minimises the
    distance between the lines, clamped to the segment; ``t`` is then the closest point to
    it on the other, and where that leaves [0, 1] it is clamped and ``s`` found again.
    Written out because neither NumPy nor SciPy has it.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e = np.einsum("ki,ki->k", d1, d1), np.einsum("ki,ki->k", d2, d2)
    b, c, f = (np.einsum("ki,ki->k", *pair) for pair in ((d1, d2), (d1, r), (d2, r)))
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0, 1))
    t = (b * s + f) / e
    s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = np.clip(t, 0, 1)
    gap = p0 + s[:, None] * d1 - (q0 + t[:, None] * d2)
    return np.linalg.norm(gap, axis=1)
