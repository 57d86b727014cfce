r"""One knot of the grasp problem, built once per kind of knot as a CasADi ``Function``.

:func:`~hashi_plan.ocp.grasp.build_grasp` declares the same rows at every knot of a phase,
only the gripper's motion changing from knot to knot. Declared one CasADi operation at a time
on ``Opti``'s MX variables, those rows took most of the build (a Python-level CasADi
operation costs 50-80 us, an ``Opti.subject_to`` 250-400 us: 1.7 s for the grape's 45
knots, 0.35 s so). Here each kind of knot (:class:`KnotKind`: first, last, the end of the
approach, the touch, pressing, lifted) is written once on SX symbols, knot ``k``'s motion
entering as the numbers :func:`knot_data` packs; a knot is then one call of its kind's
function, and two
``subject_to`` (its equality rows, and its inequality rows with constant bounds). The SX
expansion inlines every call with the knot's numbers, so the solver sees the same rows as
if they had been written knot by knot.

The rows themselves are the grasp's, documented in :mod:`hashi_plan.ocp.grasp`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.ocp.rows import Rows

#: Layout of the per-knot numbers (:func:`knot_data`): the gripper-to-world rotation
#: (column-major), the apparent gravity in the gripper frame, the Euler term
#: :math:`I\alpha + \omega\times I\omega`, the gripper's world height, the knot's quadrature
#: weight and the interval to the next knot.
DATA = {"r_wg": slice(0, 9), "g_eff": slice(9, 12), "euler": slice(12, 15)}
DATA_BASE_Z, DATA_WEIGHT, DATA_DT = 15, 16, 17
N_DATA = 18

#: Layout of the state at a knot: both sticks' (d, alpha, beta), each contact's force in its
#: frame (t1, t2, n), each torsional moment, and the support force (world x, y, z). The controls
#: are the rates of the same quantities. Forces are states so that every equality constraint
#: of a stage involves states only: FATROP's structure detection reads an equality row that
#: involves a control as the start of the next stage.
STICK = (slice(0, 3), slice(3, 6))
FORCE = (slice(6, 9), slice(9, 12))
TORSION = (12, 13)
SUPPORT = slice(14, 17)
NX = 17
PYRAMID_FACES = 8


def friction_pyramid() -> ca.DM:
    """The polyhedral friction cone's face normals ``(8, 2)``: the regular 8-sided pyramid
    inscribed in the circular cone, ``|t . d_j| <= mu cos(pi/8) n`` written as
    ``(d_j / cos(pi/8)) . t <= mu n``. Linear, so it has no degenerate apex at ``n = 0``
    (unlike the squared second-order cone), and conservative by at most
    ``1 - cos(pi/8) = 7.6 %``."""
    angles = np.arange(PYRAMID_FACES) * 2 * np.pi / PYRAMID_FACES
    return ca.DM(np.column_stack([np.cos(angles), np.sin(angles)]) / np.cos(np.pi / PYRAMID_FACES))


@dataclass(frozen=True)
class GraspContext:
    """What every knot of one grasp problem shares (SI units, gripper frame G); filled by
    :func:`~hashi_plan.ocp.grasp.build_grasp`.

    Attributes:
        stick_functions: both sticks' :func:`~hashi_plan.ocp.stick_model.stick_function`.
        ranges: both sticks' :func:`~hashi_plan.ocp.grasp.joint_ranges`.
        contacts: the scene's two contacts.
        start: the state at knot 0 ``(NX,)``.
        resting: the support force carrying the item at rest, world [N].
        end_load: the last knot's contact-0 (normal force [N], torsion [N m]), or ``None``.
        line: unit grasp line, stick 0's contact to stick 1's.
        half_width: the item's extent from its centre toward each stick [m].
        com_in_gripper: the item's centre of mass [m].
        shaft_points: (distance above the tip [m], rod bending profile there) of each
            shaft-clearance point.
        mu, mu_t, mu_s: the contacts', their torsional and the support's friction
            coefficients over the margin.
        compliance: a contact's series compliance, item dent and rod bending [m/N].
        contact_stiffness, rod_stiffness: the item's and the rod tip's [N/m].
        lowest_tip: least world height of a tip centre [m].
        min_squeeze, damage_force: least (once lifted) and most normal force [N].
        sensor_force_bound, sensor_torque_bound, horn_torque, horn_speed, platform_force,
            platform_speed: the enforced limits [N, N m, N m, rad/s, N, m/s].
        sock_radius, stick_radius, item_height: [m]; mass: the item's [kg].
        weights: the objective's weights (:class:`~hashi_plan.ocp.grasp.GraspOptions`).
        slack_families: the elastic problem's limit families; elastic: relax them.
    """

    stick_functions: tuple
    ranges: tuple
    contacts: tuple
    start: np.ndarray
    resting: np.ndarray
    end_load: tuple[float, float] | None
    line: np.ndarray
    half_width: tuple[float, float]
    com_in_gripper: np.ndarray
    shaft_points: tuple[tuple[float, float], ...]
    mu: float
    mu_t: float
    mu_s: float
    compliance: float
    contact_stiffness: float
    rod_stiffness: float
    lowest_tip: float
    min_squeeze: float
    damage_force: float
    sensor_force_bound: float
    sensor_torque_bound: float
    horn_torque: float
    horn_speed: float
    platform_force: float
    platform_speed: float
    sock_radius: float
    stick_radius: float
    item_height: float
    mass: float
    weights: dict
    slack_families: tuple[str, ...]
    elastic: bool


@dataclass(frozen=True)
class KnotKind:
    """Which of the grasp's rows a knot has (all other knots with the same flags share them).

    Attributes:
        first: knot 0, fixed whole to the start.
        last: the last knot (no rates, no interval).
        pre: the end of the approach (tip at the pre-grasp point).
        touch: the touch (tip at the touching point, no force yet).
        pressing: after the touch (force in the cones, the tip pushed in).
        lifted: from the lift on (the support carries nothing).
        end_load: the last knot's contact-0 load is pinned.
    """

    first: bool
    last: bool
    pre: bool
    touch: bool
    pressing: bool
    lifted: bool
    end_load: bool


@dataclass(frozen=True)
class KnotRows:
    """A kind of knot's rows: ``function(x, u, relax, data) -> (equalities, inequalities,
    cost)``, the equalities held at zero and the inequalities within ``lower``..``upper``."""

    function: ca.Function
    lower: np.ndarray
    upper: np.ndarray


def knot_data(r_wg, g_eff, euler, base_z: float, weight: float, dt: float) -> np.ndarray:
    """Knot ``k``'s numbers in the layout of :data:`DATA` (``dt`` 0 at the last knot)."""
    data = np.zeros(N_DATA)
    data[DATA["r_wg"]] = np.asarray(r_wg).ravel(order="F")
    data[DATA["g_eff"]] = g_eff
    data[DATA["euler"]] = euler
    data[DATA_BASE_Z], data[DATA_WEIGHT], data[DATA_DT] = base_z, weight, dt
    return data


def build_knot_rows(c: GraspContext, kind: KnotKind) -> KnotRows:
    """The rows of a ``kind`` of knot in the grasp problem ``c`` describes."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NX)
    relax_in = ca.SX.sym("relax", len(c.slack_families))
    data = ca.SX.sym("data", N_DATA)
    relax = dict(zip(c.slack_families, ca.vertsplit(relax_in), strict=True))
    r_wg = ca.reshape(data[DATA["r_wg"]], 3, 3)
    g_eff = data[DATA["g_eff"]]
    rows = Rows()
    w = c.weights
    cost = 0
    if not kind.last:
        cost += data[DATA_DT] * (w["rate"] * ca.sumsqr(u[:6]) + w["force_rate"] * ca.sumsqr(u[6:]))
    if kind.first:
        rows.equal(x, c.start)
    pyramid = friction_pyramid()
    total_force, total_moment, tips = 0, 0, []
    for stick in (0, 1):
        xi = x[STICK[stick]]
        f_local, tn = x[FORCE[stick]], x[TORSION[stick]]
        contact = c.contacts[stick]
        f_g = contact.force(f_local)
        rates = ca.DM.zeros(3) if kind.last else u[STICK[stick]]
        tip, _, _, wrench, theta, margins, rate, torque, pforce, axis, *_ = c.stick_functions[
            stick
        ](xi, rates, f_g, tn, contact.normal, g_eff)
        tips.append(tip)
        ranges = c.ranges[stick]
        rows.within(ranges["travel"][0], xi[0], ranges["travel"][1])
        rows.within(ranges["pitch"][0], theta[0], ranges["pitch"][1])
        rows.within(ranges["yaw"][0], theta[1], ranges["yaw"][1])
        rows.at_least(margins, 1e-8)
        tip_z_world = data[DATA_BASE_Z] + r_wg[2, :] @ tip
        rows.at_least(tip_z_world, c.lowest_tip)
        # The shaft above the sock stays outside the item's extent along the grasp line, over
        # the item's height; the item is dented by the sock's penetration n / k_item there,
        # and the real rod is bent back from the commanded one by the cantilever profile of
        # its tip deflection n / k_rod.
        side = -1.0 if stick == 0 else 1.0
        dent = f_local[2] / c.contact_stiffness
        bend = f_local[2] / c.rod_stiffness
        for dist, profile in c.shaft_points:
            reach = side * ca.dot(ca.DM(c.line), tip - dist * axis - ca.DM(c.com_in_gripper))
            needed = c.half_width[stick] + c.stick_radius - dent - bend * profile
            rows.at_least(reach - needed + relax["shaft clearance"], 0.0)
        if kind.pre:
            rows.equal(tip, contact.pre)
        fn = f_local[2]
        if kind.touch:
            # Touching with no force yet; the cones below degenerate at f = 0, so the squeeze
            # only starts at the next knot.
            rows.equal(tip, contact.touch)
            rows.equal(ca.vertcat(f_local, tn))
        elif kind.pressing:
            # The rigid-kinematics tip goes in by the item's dent plus the rod's bending.
            pushed = ca.DM(contact.touch) + fn * c.compliance * ca.DM(contact.normal)
            rows.equal(tip, pushed)
            rows.at_least(fn, c.min_squeeze if kind.lifted else 0.0)
            rows.at_most(pyramid @ f_local[:2] - c.mu * fn, 0.0)
            rows.at_least(tn + c.mu_t * fn, 0.0)
            rows.at_most(tn - c.mu_t * fn, 0.0)
            rows.at_most(fn - relax["damage force"], c.damage_force)
        elif not kind.first:  # knot 0 is fixed whole by the start rows
            rows.equal(ca.vertcat(f_local, tn))
        if kind.pressing:
            # Load limits. Untouched, the stick carries only its rod's weight (70 mN, 0.2 mN m
            # at the sensor) and nothing loads the servos: these rows could not bind there, so
            # they are left out.
            for value, bound, family in (
                (wrench[:3], c.sensor_force_bound, "sensor force"),
                (wrench[3:], c.sensor_torque_bound, "sensor torque"),
                (torque, c.horn_torque, "servo torque"),
            ):
                if c.elastic:
                    rows.at_most(value - relax[family], bound)
                    rows.at_least(value + relax[family], -bound)
                else:
                    rows.within(-bound, value, bound)
            rows.within(-c.platform_force, pforce, c.platform_force)
        if not kind.last:
            rows.within(-c.horn_speed, rate, c.horn_speed)
            rows.within(-c.platform_speed, rates[0], c.platform_speed)
        total_force = total_force + f_g
        # The force acts on the item where its surface is dented to: point + (n / k) normal.
        lever = ca.DM(contact.point - c.com_in_gripper) + dent * ca.DM(contact.normal)
        total_moment = total_moment + ca.cross(lever, f_g) + tn * ca.DM(contact.normal)
        tangential = f_local[0] ** 2 + f_local[1] ** 2
        cost += data[DATA_WEIGHT] * (
            w["squeeze"] * fn**2 + w["torsion"] * tn**2 + w["tangential"] * tangential
        )
    rows.at_least(ca.dot(ca.DM(c.line), tips[1] - tips[0]), 2 * c.sock_radius)
    # support and item Newton-Euler
    fs = x[SUPPORT]
    if not kind.pressing:
        # Untouched (or touching, no force yet), the item rests: the support carries its
        # weight. (Newton-Euler would say the same with a moment row that reads 0 = 0, which
        # solvers that need full-rank equality Jacobians, like FATROP, do not accept.)
        if not kind.first:
            rows.equal(fs, c.resting)
    else:
        if kind.lifted:
            rows.equal(fs)
        else:
            rows.at_least(fs[2], 0.0)
            rows.at_most(pyramid @ fs[:2] - c.mu_s * fs[2], 0.0)
        fs_g = r_wg.T @ fs
        below = r_wg.T @ ca.DM([0.0, 0.0, -0.5 * c.item_height])  # support point - COM
        total_force = total_force + fs_g
        total_moment = total_moment + ca.cross(below, fs_g)
        rows.equal(total_force, -c.mass * g_eff)
        rows.equal(total_moment, data[DATA["euler"]])
        if kind.end_load:
            rows.equal(ca.vertcat(x[FORCE[0]][2], x[TORSION[0]]), ca.DM(c.end_load))
    eq, ineq, lower, upper = rows.stacked(ca.SX(0, 1))
    function = ca.Function(
        "grasp_knot",
        [x, u, relax_in, data],
        [eq, ineq, cost],
        ["x", "u", "relax", "data"],
        ["eq", "ineq", "cost"],
    )
    return KnotRows(function, lower, upper)
