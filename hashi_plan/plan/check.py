"""Re-check every constraint of a plan from the plan file alone, in NumPy.

This is the independent twin of the CasADi problem: it rebuilds the closed-form kinematics and
the tick conversion from the file's ``geometry`` block, and recomputes the physics from the
stored trajectories (world frame):

- kinematics: ``FK(joints)`` mapped through ``pivot_in_gripper`` and the base pose is ``tip``;
  ticks are the rounded joint values and lie within the tick limits;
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
  ``support_point``;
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
  this.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import LimitError
from hashi_plan.items import signed_distance
from hashi_plan.kinematics.horn import Horn
from hashi_plan.kinematics.stick import StickKinematics
from hashi_plan.plan.phases import phase_mask
from hashi_plan.plan.schema import Plan
from hashi_plan.robot.geometry import rod_bend_profile

#: Tolerances of the re-check: positions [m], forces [N], torques [N m], and relative slack on
#: rates and servo torques, which the file only gives through finite differences and the
#: tip-point Jacobian.
TOL = {"position": 1e-6, "force": 1e-6, "torque": 1e-7, "rate": 0.03, "servo_torque": 0.05}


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


def check_plan(plan: Plan) -> list[str]:
    """All violated constraints of ``plan``, as readable lines (empty: the plan is sound)."""
    out: list[str] = []
    lim, item, geo = plan.limits, plan.item, plan.geometry
    r_wg = Rotation.from_quat(plan.base_quaternion, scalar_first=True).as_matrix()
    gravity = np.asarray(lim["gravity"])
    g_eff = gravity - plan.object_acceleration  # apparent gravity, world
    # The rods' apparent gravity is the gripper's (Plan.base_accelerations: the file's, or the
    # item's while it moves with the gripper, zero while it moves in a gripper at rest).
    rod_g = gravity - plan.base_accelerations
    mu = item["friction"] / lim["friction_margin"]
    mu_t = item["torsional_friction"] / lim["friction_margin"]
    omega = plan.object_angular_velocity
    flipping = phase_mask(plan.phases, "turning")
    mu_s = item["support_friction"] / lim["friction_margin"]
    dt = np.diff(plan.t)

    def report(name: str, excess: np.ndarray, tol: float) -> None:
        excess = np.asarray(excess, dtype=float)
        if excess.size and np.max(excess) > tol:
            k = int(np.unravel_index(np.argmax(excess), excess.shape)[0])
            out.append(f"{name} exceeded by {np.max(excess):.3g} at t = {plan.t[k]:.3f} s")

    # The shaft points and where they apply: the roll's and the flip's while a contact holds
    # the item, the grasp's (and its reversal's) at every knot. Plans written before a set was
    # recorded have none of it.
    in_hand = phase_mask(plan.phases, "in_hand")
    grasping = phase_mask(plan.phases, "grasp_line")
    shaft_sets = [
        (lim.get("shaft_heights") or (), in_hand, True),
        (lim.get("grasp_shaft_heights") or (), grasping, False),
    ]
    r_wi = _rotations(plan.object_quaternion)  # item to world, per knot
    half_extents = 0.5 * np.asarray(item["dimensions"], dtype=float)

    def item_distance(point: np.ndarray) -> np.ndarray:
        return signed_distance(item["shape"], half_extents, item.get("axis", "z"), point)

    # where a grasp holds the item up: its least squeeze applies (a roll and a flip record
    # their own least normal force)
    held_up = phase_mask(plan.phases, "held_up")
    strokes = phase_mask(plan.phases, "rolling")
    if np.any(strokes) and plan.base_acceleration is None:
        still = np.linalg.norm(plan.base_position[strokes] - plan.base_position[strokes][0], axis=1)
        report("base at rest while rolling", still, TOL["position"])

    if np.any(strokes) and "max_drill_rate" in lim:
        report("rods' common spin", common_spin(plan) - lim["max_drill_rate"], 1e-6)

    total_force = plan.support_force.copy()
    c = plan.object_position
    total_moment = np.cross(plan.support_points - c, plan.support_force)
    for index, stick in enumerate(plan.sticks):
        kin = stick_kinematics_from_plan(plan, index)
        geom = geo["sticks"][index]
        q = stick.joints
        pivot = np.asarray(geom["pivot_in_gripper"])
        try:
            tip_mount = kin.fk(q)
        except LimitError as err:  # nothing more of this stick can be re-checked
            out.append(f"stick {index} joints beyond their limits: {err}")
            continue
        tip_g = tip_mount @ pivot[:3, :3].T + pivot[:3, 3]
        tip_w = np.einsum("kij,kj->ki", r_wg, tip_g) + plan.base_position
        report(
            f"stick {index} kinematics (tip)",
            np.linalg.norm(tip_w - stick.tip, axis=1),
            TOL["position"],
        )
        for column, role in enumerate(("linear", "pitch", "yaw")):
            s = geom["servos"][role]
            ticks = np.rint(s["zero"] + s["sign"] * s["ticks_per_unit"] * q[:, column])
            report(f"stick {index} {role} ticks", np.abs(ticks - stick.ticks[:, column]), 0.0)
            report(
                f"stick {index} {role} tick limits",
                np.maximum(s["tick_min"] - ticks, ticks - s["tick_max"]),
                0.0,
            )
        for column, (lo, hi) in enumerate([kin.travel_limits, kin.pitch.limits, kin.yaw.limits]):
            report(
                f"stick {index} joint {column} range",
                np.maximum(lo - q[:, column], q[:, column] - hi),
                1e-9,
            )
        rates = np.diff(q, axis=0) / dt[:, None]
        report(
            f"stick {index} horn speed",
            np.abs(rates[:, 1:]) - lim["horn_speed"] * (1 + TOL["rate"]),
            0.0,
        )
        report(
            f"stick {index} platform speed",
            np.abs(rates[:, 0]) - lim["platform_speed"] * (1 + TOL["rate"]),
            0.0,
        )
        # servo torques: tau = J^T (-f) with the force in the pivot frame
        r_gp = pivot[:3, :3]
        f_mount = np.einsum("ji,kj->ki", r_gp, np.einsum("kji,kj->ki", r_wg, stick.contact_force))
        jac = kin.jacobian(q)
        torque = np.einsum("kij,ki->kj", jac, -f_mount)
        report(
            f"stick {index} servo torque",
            np.abs(torque[:, 1:]) - lim["horn_torque"] * (1 + TOL["servo_torque"]),
            0.0,
        )
        # the leadscrew's load: the contact force along the platform's travel (exact: the
        # torsion has no part in it)
        report(
            f"stick {index} platform force",
            np.abs(torque[:, 0]) - lim["platform_force"],
            TOL["force"],
        )
        # contact
        f, n = stick.contact_force, stick.contact_normal
        fn = np.einsum("ki,ki->k", f, n)
        ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
        active = stick.contact_active
        report(
            f"stick {index} force while not touching",
            np.where(active, 0.0, np.linalg.norm(f, axis=1) + np.abs(stick.contact_torsion)),
            TOL["force"],
        )
        # the commanded tip, bent back by the rod, touches the dented item at the contact point
        bend = (fn / geo["tip_stiffness"])[:, None] * n
        on_sock = stick.tip + geo["sock_radius"] * n - bend
        report(
            f"stick {index} contact point on the sock",
            np.where(active, np.linalg.norm(stick.contact_point - on_sock, axis=1), 0.0),
            TOL["position"],
        )
        pushed = stick.contact_surface_point + (fn / item["contact_stiffness"])[:, None] * n
        report(
            f"stick {index} contact penetration",
            np.where(active, np.linalg.norm(stick.contact_point - pushed, axis=1), 0.0),
            TOL["position"],
        )
        report(f"stick {index} normal force >= 0", np.where(active, -fn, 0.0), TOL["force"])
        if "min_squeeze" in lim:  # plans written before it was recorded: not held to it
            report(
                f"stick {index} least squeeze off the support",
                np.where(held_up & active, lim["min_squeeze"] - fn, 0.0),
                TOL["force"],
            )
        if "min_normal_force" in lim:  # likewise, the roll's or the flip's
            report(
                f"stick {index} least normal force in hand",
                np.where((strokes | flipping) & active, lim["min_normal_force"] - fn, 0.0),
                TOL["force"],
            )
        report(f"stick {index} friction cone", np.where(active, ft - mu * fn, 0.0), TOL["force"])
        # a sock the item spins against slides in torsion: the moment is the sliding
        # friction's, against the spin; otherwise within the static cone (with margin)
        spin = np.einsum("ki,ki->k", omega, n)
        sliding = active & flipping & (np.abs(spin) > 1e-12)
        kinetic = -np.sign(spin) * item["torsional_friction"] * fn
        report(
            f"stick {index} torsional friction",
            np.where(active & ~sliding, np.abs(stick.contact_torsion) - mu_t * fn, 0.0),
            TOL["torque"],
        )
        report(
            f"stick {index} sliding torsion",
            np.where(sliding, np.abs(stick.contact_torsion - kinetic), 0.0),
            TOL["torque"],
        )
        report(f"stick {index} damage force", fn - item["damage_force"], TOL["force"])
        # sensor wrench
        r_ws = Rotation.from_quat(stick.sensor_quaternion, scalar_first=True).as_matrix()
        axis = r_ws[:, :, 2]
        origin = stick.sensor_origin
        rod_point = origin + (geo["ft_sensor_offset"] + geo["rod_centre"]) * axis
        weight = geo["rod_mass"] * rod_g
        force = -f + weight
        lever = stick.tip + geo["sock_radius"] * n - origin  # rod lever arms taken undeflected
        torque_s = (
            np.cross(lever, -f)
            - stick.contact_torsion[:, None] * n
            + np.cross(rod_point - origin, weight)
        )
        wrench = np.concatenate(
            [np.einsum("kji,kj->ki", r_ws, force), np.einsum("kji,kj->ki", r_ws, torque_s)], axis=1
        )
        report(
            f"stick {index} sensor wrench model",
            np.abs(wrench - stick.sensor_wrench),
            TOL["torque"],
        )
        report(
            f"stick {index} sensor force limit", np.abs(wrench[:, :3]) - lim["sensor_force"], 1e-9
        )
        report(
            f"stick {index} sensor torque limit", np.abs(wrench[:, 3:]) - lim["sensor_torque"], 1e-9
        )
        # shafts: the points above the tip on the rod's axis keep clear of the item by the
        # shaft's radius, less the item's dent and the rod's bending there
        for heights, phases, touching in shaft_sets:
            at = np.flatnonzero(phases & active if touching else phases)
            for height in heights if at.size else ():
                shaft = stick.tip[at] - height * axis[at] - c[at]  # world, from the centre
                shaft_item = np.einsum("kji,kj->ki", r_wi[at], shaft)
                gap = item_distance(shaft_item)
                profile = rod_bend_profile(height, geo["l_c"] + geo["ft_sensor_offset"])
                dent = fn[at] / item["contact_stiffness"]
                allowance = dent + fn[at] / geo["tip_stiffness"] * profile
                excess = np.zeros(len(plan.t))
                excess[at] = geo["stick_radius"] - allowance - gap
                report(
                    f"stick {index} shaft clearance {height * 1e3:.1f} mm above the tip",
                    excess,
                    TOL["position"],
                )
        lowest = lim["support_height"] + geo["sock_radius"] + lim["support_clearance"]
        report(f"stick {index} support clearance", lowest - stick.tip[:, 2], 1e-9)
        total_force = total_force + f
        total_moment = (
            total_moment + np.cross(stick.contact_point - c, f) + stick.contact_torsion[:, None] * n
        )
    # the sticks apart: the socks (spheres) and the rods below the sensors (cylinders)
    s0, s1 = plan.sticks
    report(
        "socks apart",
        2 * geo["sock_radius"] - np.linalg.norm(s1.tip - s0.tip, axis=1),
        TOL["position"],
    )
    rods = segment_distance(s0.sensor_origin, s0.tip, s1.sensor_origin, s1.tip)
    report("rods apart", 2 * geo["stick_radius"] - rods, TOL["position"])
    # support
    fs = plan.support_force
    lifted = phase_mask(plan.phases, "lifted")
    report(
        "support force after lift-off",
        np.where(lifted, np.linalg.norm(fs, axis=1), 0.0),
        TOL["force"],
    )
    report("support normal force >= 0", -fs[:, 2], TOL["force"])
    report(
        "support friction cone", np.linalg.norm(fs[:, :2], axis=1) - mu_s * fs[:, 2], TOL["force"]
    )
    # item Newton-Euler
    report(
        "item force balance",
        np.linalg.norm(total_force + item["mass"] * g_eff, axis=1),
        TOL["force"],
    )
    inertia_w = np.einsum("kij,j,klj->kil", r_wi, np.asarray(item["inertia"]), r_wi)
    w, a = plan.object_angular_velocity, plan.object_angular_acceleration
    euler = np.einsum("kij,kj->ki", inertia_w, a) + np.cross(
        w, np.einsum("kij,kj->ki", inertia_w, w)
    )
    report("item moment balance", np.linalg.norm(total_moment - euler, axis=1), TOL["torque"])
    return out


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
