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
  a rack (``limits["rack"]``), until the transport, the socks and the pivots inside its slot
  and over its floor (the tips then down to the floor, not the support).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.plan.check_fixtures import check_container, check_rack
from hashi_plan.plan.check_shelf import check_shelf, shelf_stick
from hashi_plan.plan.check_sliding import check_sliding
from hashi_plan.plan.check_sticks import (
    check_apart,
    check_contact,
    check_sensor,
    check_shafts,
    check_stick_hardware,
    segment_distance,
    stick_kinematics_from_plan,
)
from hashi_plan.plan.findings import (
    TOL,
    Check,
    CheckContext,
    Finding,
    Findings,
    check_context,
    rotations,
)
from hashi_plan.plan.phases import phase_mask
from hashi_plan.plan.schema import Plan
from hashi_plan.rack import Rack

__all__ = [
    "PATH_TOL",
    "TOL",
    "TURN_TOL",
    "Check",
    "Finding",
    "check_plan",
    "common_spin",
    "drift",
    "increments",
    "segment_distance",
    "stick_kinematics_from_plan",
]


def check_plan(plan: Plan) -> list[Finding]:
    """All violated constraints of ``plan`` (empty: the plan is sound), each where it is
    exceeded most; ``str(finding)`` reads as a line."""
    found = Findings(plan)
    ctx = check_context(plan)
    _check_motion(plan, ctx, found)
    c = plan.object_position
    total_force = plan.support_force.copy()
    total_moment = np.cross(plan.support_points - c, plan.support_force) + plan.support_torques
    for index, stick in enumerate(plan.sticks):
        check_stick_hardware(plan, ctx, found, index)
        fn = check_contact(plan, ctx, found, index)
        check_sensor(plan, ctx, found, index)
        if shelf_stick(plan) == index:  # a shelf lies along the item: its own clearance
            check_shelf(plan, ctx, found, index, fn)
        else:
            check_shafts(plan, ctx, found, index, fn)
        check_container(plan, ctx, found, index)
        check_rack(plan, ctx, found, index)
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
    check_apart(plan, ctx, found)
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


def _check_motion(plan: Plan, ctx: CheckContext, found: Findings) -> None:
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


def _check_support(plan: Plan, ctx: CheckContext, found: Findings) -> None:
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
    if np.any(sliding):
        check_sliding(plan, ctx, found)


def common_spin(plan: Plan) -> np.ndarray:
    """The rods' common spin relative to the item over each interval that ends in a roll
    knot, at the interval's start [rad/s]: half the difference of each rod's spin relative to
    the item about its contact's mean inward normal, every turn the axial vector of the skew
    part of the rotation from knot to knot, as the roll's row has it
    (:func:`hashi_plan.primitives.roll.template.common_spin`)."""
    item = rotations(plan.object_quaternion)
    rods = [rotations(s.sensor_quaternion) for s in plan.sticks]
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


def _vee(m: np.ndarray) -> np.ndarray:
    """The axial vector of the skew part of a 3x3 matrix."""
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
