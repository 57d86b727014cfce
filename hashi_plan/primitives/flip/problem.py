r"""The flip problem: the forces and stick motions that turn a pinched item over on the support.

One stroke of a flip (:func:`hashi_plan.primitives.flip.solve.plan_flip` plans one, or two with a
regrasp between them): the item is pinched on a line along the gripper's x axis whose contact
normals lie along it (the ends of a round item's axis, the flat end faces of a box), and
turned about that line (180 degrees, or a quarter turn per stroke) while its lowest point
stays on the support: it rolls (a round profile) or pivots edge over edge (a cornered
one), as :mod:`hashi_plan.primitives.flip.tumble` lays out exactly. The arm carries the gripper
along with the line (:mod:`hashi_plan.primitives.flip.setup`), so the sticks squeeze, push the line
around and brake it once the centre has passed over the support point, with little motion of their
own. Contact modes, in order: both socks sticking in translation and *spinning* about their normals
(the item turns about the line through the two contacts, so each sock slides in torsion), the
support sticking (rolling or pivoting); then, to leave it, the squeeze released and the socks
backed off; or, to hold it, the support unloaded and the item lifted by the arm.

Everything the item does is prescribed (the path, then rest or the arm's lift), so the problem
is a force and kinematics problem per knot. Gripper frame G; decision variables at knot k: the
stick states :math:`x_k` (6), the contact forces :math:`f_{i,k}` (on the item, G) and torsions
:math:`\tau_{i,k}`, the support force :math:`F_k` (G) and where it acts on the face that
touches, :math:`q = a + \lambda(b - a)`, :math:`\lambda\in[0, 1]` (together the state,
:data:`NX` values), and their rates on each interval (the controls,
:math:`X_{k+1} = X_k + \Delta t\,U_k`).

Constraints at every knot after the first (socks touching with no force, fixed):

- contact at the fixed material point :math:`u_i` of the grasp: :math:`c = p + R u_i`,
  inward normal :math:`\nu = R\nu_i^0`; commanded tip :math:`c - r\nu + f_n(1/k_{item} +
  1/k_{rod})\nu` (the position servos squeeze through the dent and the rod's bending);
- torsion, sliding: where the item spins relative to the sock (:math:`\omega\cdot\nu\ne 0`) the
  sock's moment about the normal is the sliding friction
  :math:`\tau_i = -\mu_t f_n\,\mathrm{sign}(\omega\cdot\nu)` (nominal :math:`\mu_t`: the load it
  really is); at rest the static soft-finger cone :math:`|\tau_i| \le (\mu_t/s) f_n`;
- friction cones (the 8-sided pyramid inscribed in :math:`\lVert f_t\rVert \le (\mu/s) f_n`,
  linear, as in the grasp),
  :math:`f_{min} \le f_n \le` damage force (:math:`f_n \ge 0` while releasing, zero at the
  end); the support :math:`\lVert F_t\rVert \le (\mu_s/s) F_n`, :math:`F_n \ge F_{min}` while it
  carries the item, :math:`F = 0` once lifted;
- item Newton-Euler in G: :math:`\sum f + F = m(\ddot p - g_{app})`,
  :math:`\sum (c_i - p)\times f_i + \tau_i\nu_i + (q - p)\times F = I\alpha + \omega\times I\omega`;
- every limit of the grasp: sensor force and torque per axis, servo ranges, speeds and torques,
  platform travel, speed and force; tips above the support; each shaft (2 and 4 sock radii
  above the tip) clear of the item by its radius, less the dent and the rod's bending there
  (the item's signed distance, or a lower bound of it for a round item).

The contact points are fixed material points of the item and the normals lie along the line,
so the item's turn is pure spin at each sock; the sticks' own small tilts (the squeeze changes
the commanded tips by the compliance) would roll the sock's touching point over the sock by
:math:`r\,\Delta\phi`, which the model leaves out (the MuJoCo verification has it).

Objective: :math:`\sum_k \Delta t\,[w_n f_n^2 + w_t\lVert f_t\rVert^2 + w_v\lVert\dot x\rVert^2]
+ w_{\dot f}\sum_k \lVert f_{k+1} - f_k\rVert^2/\Delta t`: the least squeeze, smoothly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hashi_plan.errors import LimitError
from hashi_plan.items import Item
from hashi_plan.primitives.core.clearance import item_gap, shaft_allowance
from hashi_plan.primitives.core.contact import friction_pyramid
from hashi_plan.primitives.core.rows import Rows
from hashi_plan.primitives.core.stick_model import stick_function, tree_coordinates
from hashi_plan.primitives.core.stick_rows import LoadLimits, load_rows, pose_rows
from hashi_plan.primitives.grasp.problem import GraspOptions
from hashi_plan.robot.geometry import in_hand_shaft_points, tip_bending_stiffness
from hashi_plan.robot.limits import (
    joint_ranges,
    sensor_bounds,
    usable_limits,
)
from hashi_plan.robot.model import Robot

ENDS = ("place", "hold")
SOLVERS = ("ipopt", "fatrop")
#: How a flip is made (:mod:`hashi_plan.primitives.flip.solve` describes each): ``"line"`` turns the
#: item over about one grasp line, ``"regrasp"`` by two quarter turns with a regrasp while it
#: stands on its side, ``"auto"`` the first unless the item is too thin for it.
STRATEGIES = ("auto", "line", "regrasp")
#: The regular 8-sided pyramid inscribed in the friction cone, as the grasp uses: linear, so
#: it has no degenerate apex when a contact lets go (conservative by at most 7.6 %).
PYRAMID = friction_pyramid()
#: Layout of the state at a knot: both sticks' (d, alpha, beta), each contact's force (G),
#: each torsional moment, the support force (G) and where on the touching face it acts. The
#: controls are their rates; every equality row of a stage involves states only.
FORCE = (slice(6, 9), slice(9, 12))
TORSION = (12, 13)
SUPPORT = slice(14, 17)
WHERE = 17
NX = 18
#: Limits the elastic (diagnostic) flip may exceed, and the cost per unit of each: the friction
#: coefficients (with margin) of the support and the socks, the damage force [N] and the sensor
#: torque [N m].
SLACK_FAMILIES = ("support friction", "sock friction", "damage force", "sensor torque")
ELASTIC_WEIGHT = {
    "support friction": 1e2,
    "sock friction": 1e2,
    "damage force": 1e2,
    "sensor torque": 1e4,
}


@dataclass(frozen=True)
class FlipOptions:
    """Options of the flip (SI units).

    Attributes:
        end: ``"place"`` (release the item flipped on the support and back off) or ``"hold"``
            (take it off the support and lift it with the arm).
        angle: the turn about the grasp line [rad]; positive tips the item toward -y (world).
        strategy: ``"auto"``, ``"line"`` or ``"regrasp"`` (:data:`STRATEGIES`).
        line_offset: the grasp line's offset from the centre of mass toward the end that rises
            [m]; ``None`` chooses: 0 for a round profile, which rolls, and half the item's
            half-length for a cornered one, which the line must lift by its far end (pushed at
            its centre it slides before it tips); for a regrasp, the half-length less a sock
            radius.
        duration: time for the turn [s]; dt: knot spacing [s].
        squeeze_time: time to squeeze before the turn [s].
        release_time: time to release the squeeze (place) or to take the item's weight off the
            support (hold) [s]; lift, lift_time: the arm's lift when holding [m, s].
        min_normal_force: least normal force at each sock while turning [N];
            min_support_force: least normal force on the support while it carries the item [N].
        regrasp_normal_force: least normal force at each sock in a regrasp's strokes [N]: the
            item stands on its narrow side between them, and a stroke that lands it a few
            degrees off lets it fall back. One horn tick moves a tip about 0.2 mm, some 0.03 N
            through soft food and the rod. In MuJoCo the 0.05 N least squeeze lost the salmon
            slice near the stand; 0.10-0.20 N kept it with the F/T sensor 45 mm above the
            pivot and 0.10-0.18 N with it 36 mm above (the rod then stiffer), 0.25 N read
            over the sensor range or dropped it; 0.15 N holds it at both.
        weights: ``squeeze``, ``tangential`` [1/(N^2 s)], ``rate`` [s], ``force_rate`` [s/N^2].
        grasp: options of the grasp that starts the flip; its ``friction_margin`` is the flip's
            too, and its ``open_distance`` how far the socks back off after a place.
        solver: ``"ipopt"`` or ``"fatrop"`` (the problem is laid out in stages for it).
        max_iterations: solver iteration limit.
    """

    end: str = "place"
    strategy: str = "auto"
    angle: float = np.pi
    line_offset: float | None = None
    duration: float = 3.0
    dt: float = 0.1
    squeeze_time: float = 0.4
    release_time: float = 0.4
    lift: float = 0.03
    lift_time: float = 1.0
    min_normal_force: float = 0.05
    min_support_force: float = 0.01
    regrasp_normal_force: float = 0.15
    weights: dict[str, float] = field(
        default_factory=lambda: {
            "squeeze": 1.0,
            "tangential": 0.1,
            "rate": 1e-2,
            "force_rate": 1e-3,
        }
    )
    grasp: GraspOptions = field(default_factory=GraspOptions)
    solver: str = "ipopt"
    max_iterations: int = 300


@dataclass(frozen=True)
class FlipTrack:
    """The item's prescribed motion in the gripper frame G at K knots (see
    :func:`hashi_plan.primitives.flip.solve.flip_track`).

    Attributes:
        times [s]; phases: phase name per knot.
        centre [m], rotation (item to G), velocity [m/s] and acceleration [m/s^2] (relative
        to G), angular_velocity [rad/s], angular_acceleration [rad/s^2]: the item, G.
        gravity: apparent gravity in G, :math:`R^T(g - a_{base})` [m/s^2].
        support: ends of the touching face, ``(K, 2, 3)`` G [m]; NaN once lifted.
        base_position, base_velocity, base_acceleration, base_rotation: the gripper in the
            world [m, m/s, m/s^2] (rotation ``(K, 3, 3)``, constant).
        released: the sock forces are zero at the last knot.
    """

    times: np.ndarray
    phases: tuple[str, ...]
    centre: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray
    gravity: np.ndarray
    support: np.ndarray
    base_position: np.ndarray
    base_velocity: np.ndarray
    base_acceleration: np.ndarray
    base_rotation: np.ndarray
    released: bool


@dataclass
class FlipProblem:
    """The built flip NLP and handles to its variables, one entry per knot."""

    opti: ca.Opti
    track: FlipTrack
    start: dict
    points: tuple[np.ndarray, np.ndarray]
    x: list
    force: list
    torsion: list
    support: list
    where: list
    slack: dict = field(default_factory=dict)


def build_flip(
    robot: Robot,
    item: Item,
    start: dict,
    track: FlipTrack,
    options: FlipOptions,
    elastic: bool = False,
) -> FlipProblem:
    """Build the flip NLP (see the module docstring); nothing is solved.

    Args:
        start: the state the flip starts from, gripper frame: socks touching with no force
            (:attr:`hashi_plan.primitives.flip.setup.FlipSetup.start`).
        track: the item's motion, whose first knot is ``start``.
        elastic: the diagnostic problem: each family of :data:`SLACK_FAMILIES` may be exceeded
            by a slack (one per family, over the whole flip) at a cost of
            :data:`ELASTIC_WEIGHT` per unit, so that it always solves and says which limit
            binds and by how much.
    """
    g = robot.geometry
    fns = [stick_function(robot, 0), stick_function(robot, 1)]
    usable = usable_limits(robot, options.grasp)
    loads = LoadLimits(
        *sensor_bounds(robot, options.grasp.sensor_limit),
        usable["horn_torque"],
        usable["platform_force"],
    )
    mu = item.friction / options.grasp.friction_margin
    mu_t = item.torsional_friction
    mu_s = item.support_friction / options.grasp.friction_margin
    k_rod = tip_bending_stiffness(g)
    compliance = 1.0 / item.contact_stiffness + 1.0 / k_rod
    shaft_points = in_hand_shaft_points(g)
    w = options.weights
    n_knots = len(track.times)
    dts = np.diff(track.times)
    points = tuple(np.asarray(u, dtype=float) for u in start["surface"])
    normals = tuple(-item.normal_at(u) for u in points)  # inward, item frame
    clearance = g.sock_radius + options.grasp.support_clearance
    support_height = options.grasp.support_height

    opti = ca.Opti()
    # Elastic slacks are global: that problem goes to IPOPT, whose layout does not matter.
    slack = {name: opti.variable() for name in SLACK_FAMILIES} if elastic else {}
    relax = {name: slack.get(name, 0) for name in SLACK_FAMILIES}
    for value in slack.values():
        opti.subject_to(value >= 0)
        opti.set_initial(value, 1.0)
    start_state = np.concatenate(
        [*start["x"], *start["force"], start["torsion"], start["support"], [0.5]]
    )
    # Stage order, as FATROP's structure detection reads it: the state, the rates to the next
    # state, the next state, the gap row, then the stage's own rows (states only in equalities).
    # A stage's own rows are collected and declared together
    # (:mod:`hashi_plan.primitives.core.rows`), before the next stage's gap row.
    states, rates_of = [], []
    x_next = opti.variable(NX)
    cost = 0
    rows = Rows()
    for k in range(n_knots):
        rows.declare(opti)  # stage k - 1's
        state = x_next
        states.append(state)
        if k < n_knots - 1:
            control = opti.variable(NX)
            x_next = opti.variable(NX)
            opti.subject_to(x_next == state + dts[k] * control)
            rates_of.append(control)
            cost += w["force_rate"] * dts[k] * ca.sumsqr(control[6:12])
        if k == 0:
            rows.equal(state, start_state)
        dt = dts[min(k, n_knots - 2)]
        r_gi, p = track.rotation[k], track.centre[k]
        omega, gravity = track.angular_velocity[k], track.gravity[k]
        up = track.base_rotation[k].T @ np.array([0.0, 0.0, 1.0])
        rates = rates_of[k][:6] if k < n_knots - 1 else ca.DM.zeros(6)
        cost += dt * w["rate"] * ca.sumsqr(rates)
        total_force, total_moment = 0, 0
        for i in (0, 1):
            x = state[3 * i : 3 * i + 3]
            f, tau = state[FORCE[i]], state[TORSION[i]]
            normal = r_gi @ normals[i]
            point = p + r_gi @ points[i]
            fn = ca.dot(f, ca.DM(normal))
            out = fns[i](x, rates[3 * i : 3 * i + 3], f, tau, normal, gravity)
            tip, wrench, theta, margins, servo_rate, torque, pforce, axis_g = (
                out[j] for j in (0, 3, 4, 5, 6, 7, 8, 9)
            )
            if k < n_knots - 1:
                speed = usable["platform_speed"]
                rows.within(-speed, rates[3 * i], speed)
                horn = usable["horn_speed"]
                rows.within(-horn, servo_rate, horn)
            tangential = f - fn * normal
            cost += dt * (w["squeeze"] * fn**2 + w["tangential"] * ca.sumsqr(tangential))
            if k == 0:
                continue
            dented = point + fn / item.contact_stiffness * normal
            rows.equal(tip, point - g.sock_radius * normal + fn * compliance * normal)
            pose_rows(rows, joint_ranges(robot.sticks[i]), x[0], theta, margins)
            load_rows(
                rows,
                loads,
                wrench=wrench,
                servo_torque=torque,
                platform_force=pforce,
                # the flip's elastic problem relaxes the sensor torque alone
                relax={"sensor torque": relax["sensor torque"]} if elastic else None,
            )
            releasing = track.released and track.phases[k] == "release"
            if track.released and k == n_knots - 1:
                # let go: no force and no moment (the cone rows would be 0 <= 0, degenerate)
                rows.equal(f)
                rows.equal(tau)
            else:
                rows.at_least(fn, 0.0 if releasing else options.min_normal_force)
                rows.at_most(fn - relax["damage force"], item.damage_force)
                grip = (mu + relax["sock friction"]) * fn
                rows.at_most(PYRAMID @ (_tangent_basis(normal).T @ f) - grip, 0.0)
                spin = float(omega @ normal)
                if abs(spin) > 1e-12:
                    rows.equal(tau, -np.sign(spin) * mu_t * fn)
                else:
                    limit = mu_t / options.grasp.friction_margin * fn
                    rows.at_most(tau - limit, 0.0)
                    rows.at_least(tau + limit, 0.0)
            world_z = track.base_position[k][2] + (track.base_rotation[k] @ tip)[2]
            rows.at_least(world_z, support_height + clearance)
            # the shaft clears the item by its radius, less the grasp's allowances for the
            # item's dent and the rod's bending
            for dist, profile in shaft_points:
                shaft = r_gi.T @ (tip - dist * axis_g - p)  # item frame
                allowance = shaft_allowance(fn, item.contact_stiffness, k_rod, profile)
                rows.at_least(item_gap(item, shaft) + allowance, g.stick_radius)
            total_force = total_force + f
            total_moment = total_moment + ca.cross(dented - p, f) + tau * normal
        if k == 0:
            continue
        support, lam = state[SUPPORT], state[WHERE]
        if np.all(np.isfinite(track.support[k])):
            a, b = (ca.DM(track.support[k][j]) for j in (0, 1))
            rows.within(0.0, lam, 1.0)
            where = a + lam * (b - a)
            normal_force = ca.dot(support, ca.DM(up))
            tangential = support - normal_force * up
            rows.at_least(normal_force, options.min_support_force)
            reach = (mu_s + relax["support friction"]) * normal_force
            rows.at_most(PYRAMID @ (_tangent_basis(up).T @ support) - reach, 0.0)
            total_moment = total_moment + ca.cross(where - p, support)
        else:
            rows.equal(support)
            rows.equal(lam, 0.5)
        total_force = total_force + support
        if track.released and k == n_knots - 1:
            # Let go, at rest: the support carries the weight from below the centre. (Newton-
            # Euler would say so with moment rows that read 0 = 0, which FATROP, needing a
            # full-rank equality Jacobian, does not accept.)
            rows.equal(support, -item.mass * gravity)
            rows.equal(lam, _below(track.support[k], p, up))
            continue
        inertia = r_gi @ np.diag(item.inertia) @ r_gi.T
        euler = inertia @ track.angular_acceleration[k] + np.cross(omega, inertia @ omega)
        rows.equal(total_force, item.mass * (track.acceleration[k] - gravity))
        rows.equal(total_moment, euler)
    rows.declare(opti)  # the last stage's
    opti.minimize(cost + sum(ELASTIC_WEIGHT[name] * value for name, value in slack.items()))
    _initial_guess(robot, item, opti, start, track, points, normals, states)
    return FlipProblem(
        opti,
        track,
        start,
        points,
        x=[x[:6] for x in states],
        force=[[x[FORCE[0]], x[FORCE[1]]] for x in states],
        torsion=[[x[TORSION[0]], x[TORSION[1]]] for x in states],
        support=[x[SUPPORT] for x in states],
        where=[x[WHERE] for x in states],
        slack=slack,
    )


def _below(ends: np.ndarray, centre: np.ndarray, up: np.ndarray) -> float:
    """Where on the touching face ``ends`` the point below ``centre`` lies (0 at its first
    end, 1 at its second; 0.5 on a point contact)."""
    span = ends[1] - ends[0]
    flat = span - (span @ up) * up
    if np.linalg.norm(flat) < 1e-12:
        return 0.5
    return float(np.clip((centre - ends[0]) @ flat / (flat @ flat), 0.0, 1.0))


def _tangent_basis(normal: np.ndarray) -> ca.DM:
    """Two unit tangents ``(3, 2)`` completing ``normal`` to a right-handed frame."""
    helper = np.array([0.0, 1.0, 0.0]) if abs(normal[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    t1 = np.cross(normal, helper)
    t1 /= np.linalg.norm(t1)
    return ca.DM(np.column_stack([t1, np.cross(normal, t1)]))


def _initial_guess(robot, item, opti, start, track, points, normals, states):
    """The sticks on the prescribed contacts (closed-form IK), the start's forces, the weight
    on the support while it carries the item."""
    r = robot.geometry.sock_radius
    guess = np.zeros((len(track.times), NX))
    for i in (0, 1):
        tips = [
            track.centre[k] + track.rotation[k] @ points[i] - r * (track.rotation[k] @ normals[i])
            for k in range(len(track.times))
        ]
        try:
            joints = robot.sticks[i].ik(robot.tip_in_mount(i, np.array(tips)))
            guess[:, 3 * i : 3 * i + 3] = tree_coordinates(robot, i, joints)
        except LimitError:
            guess[:, 3 * i : 3 * i + 3] = start["x"][i]
        guess[:, FORCE[i]] = start["force"][i]
    weight = -item.mass * track.gravity
    lifted = ~np.all(np.isfinite(track.support), axis=(1, 2))
    guess[:, SUPPORT] = np.where(lifted[:, None], 0.0, weight)
    guess[:, WHERE] = 0.5
    for k, state in enumerate(states):
        opti.set_initial(state, guess[k])
