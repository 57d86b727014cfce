r"""The flip problem: the forces and stick motions that turn a pinched item over on the support.

Strategy (the one :func:`hashi_plan.ocp.flip_solve.plan_flip` plans): the item is pinched on a
line along the gripper's x axis whose contact normals lie along it (the ends of a round item's
axis, the flat end faces of a box), and turned 180 degrees about that line while its lowest
point stays on the support: it rolls (a round profile) or pivots edge over edge (a cornered
one), as :mod:`hashi_plan.ocp.tumble` lays out exactly. The arm carries the gripper along with
the line (:mod:`hashi_plan.ocp.flip_setup`), so the sticks squeeze, push the line around and
brake it once the centre has passed over the support point, with little motion of their own.
Contact modes, in order: both socks sticking in translation and *spinning* about their normals
(the item turns about the line through the two contacts, so each sock slides in torsion), the
support sticking (rolling or pivoting); then, to leave it, the squeeze released and the socks
backed off; or, to hold it, the support unloaded and the item lifted by the arm.

Everything the item does is prescribed (the path, then rest or the arm's lift), so the problem
is a force and kinematics problem per knot. Gripper frame G; decision variables at knot k: the
stick states :math:`x_k` (6), the contact forces :math:`f_{i,k}` (on the item, G), the support
force :math:`F_k` (G) and where it acts on the face that touches,
:math:`q = a + \lambda(b - a)`, :math:`\lambda\in[0, 1]`.

Constraints at every knot after the first (the grasp's, fixed):

- contact at the fixed material point :math:`u_i` of the grasp: :math:`c = p + R u_i`,
  inward normal :math:`\nu = R\nu_i^0`; commanded tip :math:`c - r\nu + f_n(1/k_{item} +
  1/k_{rod})\nu` (the position servos squeeze through the dent and the rod's bending);
- torsion, sliding: where the item spins relative to the sock (:math:`\omega\cdot\nu\ne 0`) the
  sock's moment about the normal is the sliding friction
  :math:`\tau_i = -\mu_t f_n\,\mathrm{sign}(\omega\cdot\nu)` (nominal :math:`\mu_t`: the load it
  really is); at rest the static soft-finger cone :math:`|\tau_i| \le (\mu_t/s) f_n`;
- friction cones (smooth): :math:`\lVert f_t\rVert \le (\mu/s) f_n`,
  :math:`f_{min} \le f_n \le` damage force (:math:`f_n \ge 0` while releasing, zero at the
  end); the support :math:`\lVert F_t\rVert \le (\mu_s/s) F_n`, :math:`F_n \ge F_{min}` while it
  carries the item, :math:`F = 0` once lifted;
- item Newton-Euler in G: :math:`\sum f + F = m(\ddot p - g_{app})`,
  :math:`\sum (c_i - p)\times f_i + \tau_i\nu_i + (q - p)\times F = I\alpha + \omega\times I\omega`;
- every limit of the grasp: sensor force and torque per axis, servo ranges, speeds and torques,
  platform travel, speed and force; tips above the support; each shaft (2 and 4 sock radii
  above the tip) beyond the item's extent along the grasp line.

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
from hashi_plan.ocp.grasp import (
    SENSOR_FORCE_LIMIT,
    SENSOR_TORQUE_LIMIT,
    GraspOptions,
    usable_limits,
)
from hashi_plan.ocp.stick_model import stick_function, tree_coordinates
from hashi_plan.robot.geometry import tip_bending_stiffness
from hashi_plan.robot.model import Robot

ENDS = ("place", "hold")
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
        line_offset: the grasp line's offset from the centre of mass toward the end that rises
            [m]; ``None`` chooses: 0 for a round profile, which rolls, and half the item's
            half-length for a cornered one, which the line must lift by its far end (pushed at
            its centre it slides before it tips).
        duration: time for the turn [s]; dt: knot spacing [s].
        squeeze_time: time to squeeze before the turn [s].
        release_time: time to release the squeeze (place) or to take the item's weight off the
            support (hold) [s]; lift, lift_time: the arm's lift when holding [m, s].
        min_normal_force: least normal force at each sock while turning [N];
            min_support_force: least normal force on the support while it carries the item [N].
        weights: ``squeeze``, ``tangential`` [1/(N^2 s)], ``rate`` [s], ``force_rate`` [s/N^2].
        grasp: options of the grasp that starts the flip; its ``friction_margin`` is the flip's
            too, and its ``open_distance`` how far the socks back off after a place.
        max_iterations: solver iteration limit.
    """

    end: str = "place"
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
    weights: dict[str, float] = field(
        default_factory=lambda: {
            "squeeze": 1.0,
            "tangential": 0.1,
            "rate": 1e-2,
            "force_rate": 1e-3,
        }
    )
    grasp: GraspOptions = field(default_factory=GraspOptions)
    max_iterations: int = 300


@dataclass(frozen=True)
class FlipTrack:
    """The item's prescribed motion in the gripper frame G at K knots (see
    :func:`hashi_plan.ocp.flip_solve.flip_track`).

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
        start: the state the flip starts from, gripper frame (as
            :func:`hashi_plan.ocp.roll.held_state` gives it, with ``support`` the support force).
        track: the item's motion, whose first knot is ``start``.
        elastic: the diagnostic problem: each family of :data:`SLACK_FAMILIES` may be exceeded
            by a slack (one per family, over the whole flip) at a cost of
            :data:`ELASTIC_WEIGHT` per unit, so that it always solves and says which limit
            binds and by how much.
    """
    g = robot.geometry
    fns = [stick_function(robot, 0), stick_function(robot, 1)]
    usable = usable_limits(robot, options.grasp)
    mu = item.friction / options.grasp.friction_margin
    mu_t = item.torsional_friction
    mu_s = item.support_friction / options.grasp.friction_margin
    compliance = 1.0 / item.contact_stiffness + 1.0 / tip_bending_stiffness(g)
    w = options.weights
    n_knots = len(track.times)
    dts = np.diff(track.times)
    points = tuple(np.asarray(u, dtype=float) for u in start["surface"])
    normals = tuple(-item.normal_at(u) for u in points)  # inward, item frame
    extent = item.support(np.abs(normals[0]))  # along the grasp line
    clearance = g.sock_radius + options.grasp.support_clearance
    support_height = options.grasp.support_height

    opti = ca.Opti()
    xs = [opti.variable(6) for _ in range(n_knots)]
    fs = [[opti.variable(3) for _ in (0, 1)] for _ in range(n_knots)]
    taus = [[opti.variable() for _ in (0, 1)] for _ in range(n_knots)]
    supports = [opti.variable(3) for _ in range(n_knots)]
    lams = [opti.variable() for _ in range(n_knots)]
    slack = {name: opti.variable() for name in SLACK_FAMILIES} if elastic else {}
    relax = {name: slack.get(name, 0) for name in SLACK_FAMILIES}
    for value in slack.values():
        opti.subject_to(value >= 0)
        opti.set_initial(value, 1.0)
    opti.subject_to(xs[0] == np.concatenate(start["x"]))
    for i in (0, 1):
        opti.subject_to(fs[0][i] == start["force"][i])
        opti.subject_to(taus[0][i] == start["torsion"][i])
    opti.subject_to(supports[0] == start["support"])
    opti.subject_to(lams[0] == 0.5)
    cost = 0
    for k in range(n_knots):
        dt = dts[min(k, n_knots - 2)]
        r_gi, p = track.rotation[k], track.centre[k]
        omega, gravity = track.angular_velocity[k], track.gravity[k]
        up = track.base_rotation[k].T @ np.array([0.0, 0.0, 1.0])
        rates = (xs[k + 1] - xs[k]) / dts[k] if k < n_knots - 1 else ca.DM.zeros(6)
        cost += dt * w["rate"] * ca.sumsqr(rates)
        total_force, total_moment = 0, 0
        for i in (0, 1):
            x = xs[k][3 * i : 3 * i + 3]
            f, tau = fs[k][i], taus[k][i]
            normal = r_gi @ normals[i]
            point = p + r_gi @ points[i]
            fn = ca.dot(f, ca.DM(normal))
            out = fns[i](x, rates[3 * i : 3 * i + 3], f, tau, normal, gravity)
            tip, wrench, theta, margins, servo_rate, torque, pforce, axis_g = (
                out[j] for j in (0, 3, 4, 5, 6, 7, 8, 9)
            )
            if k < n_knots - 1:
                speed = usable["platform_speed"]
                opti.subject_to(opti.bounded(-speed, rates[3 * i], speed))
                horn = usable["horn_speed"]
                opti.subject_to(opti.bounded(-horn, servo_rate, horn))
                cost += w["force_rate"] * ca.sumsqr(fs[k + 1][i] - f) / dts[k]
            tangential = f - fn * normal
            cost += dt * (w["squeeze"] * fn**2 + w["tangential"] * ca.sumsqr(tangential))
            if k == 0:
                continue
            dented = point + fn / item.contact_stiffness * normal
            opti.subject_to(tip == point - g.sock_radius * normal + fn * compliance * normal)
            kin = robot.sticks[i]
            opti.subject_to(opti.bounded(kin.travel_limits[0], x[0], kin.travel_limits[1]))
            opti.subject_to(opti.bounded(kin.pitch.limits[0], theta[0], kin.pitch.limits[1]))
            opti.subject_to(opti.bounded(kin.yaw.limits[0], theta[1], kin.yaw.limits[1]))
            opti.subject_to(margins >= 1e-8)
            opti.subject_to(opti.bounded(-SENSOR_FORCE_LIMIT, wrench[:3], SENSOR_FORCE_LIMIT))
            torque_limit = SENSOR_TORQUE_LIMIT + relax["sensor torque"]
            opti.subject_to(opti.bounded(-torque_limit, wrench[3:], torque_limit))
            opti.subject_to(opti.bounded(-usable["horn_torque"], torque, usable["horn_torque"]))
            opti.subject_to(
                opti.bounded(-usable["platform_force"], pforce, usable["platform_force"])
            )
            releasing = track.released and track.phases[k] == "release"
            opti.subject_to(fn >= (0.0 if releasing else options.min_normal_force))
            opti.subject_to(fn <= item.damage_force + relax["damage force"])
            opti.subject_to(ca.sumsqr(tangential) <= ((mu + relax["sock friction"]) * fn) ** 2)
            spin = float(omega @ normal)
            if abs(spin) > 1e-12:
                opti.subject_to(tau == -np.sign(spin) * mu_t * fn)
            else:
                limit = mu_t / options.grasp.friction_margin * fn
                opti.subject_to(opti.bounded(-limit, tau, limit))
            if track.released and k == n_knots - 1:
                opti.subject_to(f == 0)
            world_z = track.base_position[k][2] + (track.base_rotation[k] @ tip)[2]
            opti.subject_to(world_z >= support_height + clearance)
            for dist in (2.0 * g.sock_radius, 4.0 * g.sock_radius):
                shaft = tip - dist * axis_g - p
                outside = ca.dot(shaft, ca.DM(-normal))
                opti.subject_to(outside >= extent - fn / item.contact_stiffness)
            total_force = total_force + f
            total_moment = total_moment + ca.cross(dented - p, f) + tau * normal
        if k == 0:
            continue
        support = supports[k]
        if np.all(np.isfinite(track.support[k])):
            a, b = (ca.DM(track.support[k][j]) for j in (0, 1))
            opti.subject_to(opti.bounded(0.0, lams[k], 1.0))
            where = a + lams[k] * (b - a)
            normal_force = ca.dot(support, ca.DM(up))
            tangential = support - normal_force * up
            opti.subject_to(normal_force >= options.min_support_force)
            reach = mu_s + relax["support friction"]
            opti.subject_to(ca.sumsqr(tangential) <= (reach * normal_force) ** 2)
            total_moment = total_moment + ca.cross(where - p, support)
        else:
            opti.subject_to(support == 0)
            opti.subject_to(lams[k] == 0.5)
        total_force = total_force + support
        inertia = r_gi @ np.diag(item.inertia) @ r_gi.T
        euler = inertia @ track.angular_acceleration[k] + np.cross(omega, inertia @ omega)
        opti.subject_to(total_force == item.mass * (track.acceleration[k] - gravity))
        opti.subject_to(total_moment == euler)
    opti.minimize(cost + sum(ELASTIC_WEIGHT[name] * value for name, value in slack.items()))
    _initial_guess(robot, item, opti, start, track, points, normals, xs, fs, supports, lams)
    return FlipProblem(opti, track, start, points, xs, fs, taus, supports, lams, slack)


def _initial_guess(robot, item, opti, start, track, points, normals, xs, fs, supports, lams):
    """The sticks on the prescribed contacts at the grasp's squeeze (closed-form IK), the
    grasp's forces turned with the item, the rest of the weight on the support."""
    r = robot.geometry.sock_radius
    for i in (0, 1):
        tips = [
            track.centre[k] + track.rotation[k] @ points[i] - r * (track.rotation[k] @ normals[i])
            for k in range(len(track.times))
        ]
        try:
            joints = robot.sticks[i].ik(robot.tip_in_mount(i, np.array(tips)))
            guess = tree_coordinates(robot, i, joints)
        except LimitError:
            guess = np.tile(start["x"][i], (len(track.times), 1))
        for k in range(len(track.times)):
            opti.set_initial(xs[k][3 * i : 3 * i + 3], guess[k])
            opti.set_initial(fs[k][i], start["force"][i])
    weight = -item.mass * track.gravity
    for k in range(len(track.times)):
        lifted = not np.all(np.isfinite(track.support[k]))
        opti.set_initial(supports[k], 0.0 if lifted else weight[k])
        opti.set_initial(lams[k], 0.5)
