"""The re-check of each stick from the plan file: its joints and horn loops, servo and
leadscrew limits, its contact, its sensor's wrench, its rod clear of the item, and the two
sticks apart (:func:`hashi_plan.plan.check.check_plan` runs them)."""

from __future__ import annotations

import numpy as np

from hashi_plan.errors import LimitError, LinkageGeometryError
from hashi_plan.items import signed_distance
from hashi_plan.kinematics.horn import Horn
from hashi_plan.kinematics.stick import StickKinematics
from hashi_plan.plan.check_shelf import contact_on_rod, shelf_stick
from hashi_plan.plan.findings import TOL, Check, CheckContext, Finding, Findings, rotations
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.geometry import rod_bend_profile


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


def joint_kinematics(kin: StickKinematics, q: np.ndarray):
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


def check_stick_hardware(plan: Plan, ctx: CheckContext, found: Findings, index: int) -> None:
    """A stick's kinematics, ticks, joint ranges, servo and platform speeds and loads."""
    stick, lim = plan.sticks[index], ctx.lim
    kin = stick_kinematics_from_plan(plan, index)
    geom = ctx.geo["sticks"][index]
    q = stick.joints
    ranges = [kin.travel_limits, kin.pitch.limits, kin.yaw.limits]
    for column, (role, (lo, hi)) in enumerate(zip(("travel", "pitch", "yaw"), ranges, strict=True)):
        beyond = np.maximum(lo - q[:, column], q[:, column] - hi)
        found.report(Check.JOINT_RANGE, beyond, 1e-9, index, role)
    tip_mount, jac, reasons = joint_kinematics(kin, q)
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


def check_contact(plan: Plan, ctx: CheckContext, found: Findings, index: int) -> np.ndarray:
    """A contact's geometry, squeeze, friction and torsion; returns its normal force [N]."""
    stick, lim, item = plan.sticks[index], ctx.lim, ctx.item
    f, n = stick.contact_force, stick.contact_normal
    fn = np.einsum("ki,ki->k", f, n)
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    active = stick.contact_active
    idle = np.linalg.norm(f, axis=1) + np.abs(stick.contact_torsion)
    found.report(Check.FORCE_NOT_TOUCHING, np.where(active, 0.0, idle), TOL["force"], index)
    # the commanded stick, bent back, touches the dented item at the contact point: on its
    # sock, or on a shelf's shaft
    on_rod, bend = contact_on_rod(plan, ctx, index, fn)
    off_rod = np.linalg.norm(stick.contact_point - on_rod + bend[:, None] * n, axis=1)
    where = Check.CONTACT_ON_SHAFT if shelf_stick(plan) == index else Check.CONTACT_ON_SOCK
    found.report(where, np.where(active, off_rod, 0.0), TOL["position"], index)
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


def check_sensor(plan: Plan, ctx: CheckContext, found: Findings, index: int) -> None:
    """The sensor wrench recomputed from the contact and the rod's weight, and its limits."""
    stick, geo, lim = plan.sticks[index], ctx.geo, ctx.lim
    f, n = stick.contact_force, stick.contact_normal
    r_ws = rotations(stick.sensor_quaternion)
    axis = r_ws[:, :, 2]
    origin = stick.sensor_origin
    rod_point = origin + (geo["ft_sensor_offset"] + geo["rod_centre"]) * axis
    weight = geo["rod_mass"] * ctx.rod_g
    force = -f + weight
    fn = np.einsum("ki,ki->k", f, n)
    lever = contact_on_rod(plan, ctx, index, fn)[0] - origin  # rod lever arms undeflected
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


def check_shafts(plan: Plan, ctx: CheckContext, found: Findings, index: int, fn) -> None:
    """The points above the tip on the rod's axis keep clear of the item by the shaft's
    radius, less the item's dent and the rod's bending there (the item's exact distance)."""
    stick, item, geo = plan.sticks[index], ctx.item, ctx.geo
    axis = rotations(stick.sensor_quaternion)[:, :, 2]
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


def check_apart(plan: Plan, ctx: CheckContext, found: Findings) -> None:
    """The socks (spheres) and the rods below the sensors (cylinders) apart."""
    s0, s1 = plan.sticks
    socks = 2 * ctx.geo["sock_radius"] - np.linalg.norm(s1.tip - s0.tip, axis=1)
    found.report(Check.SOCKS_APART, socks, TOL["position"])
    rods = segment_distance(s0.sensor_origin, s0.tip, s1.sensor_origin, s1.tip)
    found.report(Check.RODS_APART, 2 * ctx.geo["stick_radius"] - rods, TOL["position"])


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
