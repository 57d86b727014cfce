r"""One knot of the grasp problem, built once per kind of knot as a CasADi ``Function``.

:func:`~hashi_plan.primitives.grasp.template.build_grasp_template` declares the same rows at every
knot of a phase, only the gripper's motion changing from knot to knot. Declared one CasADi operation
at a time on ``Opti``'s MX variables, those rows took most of the build (a Python-level CasADi
operation costs 50-80 us, an ``Opti.subject_to`` 250-400 us: 1.7 s for the grape's 45
knots, 0.35 s so). Here each kind of knot (:class:`KnotKind`: first, last, the end of the
approach, the touch, pressing, lifted) is written once on SX symbols; a knot is then one call
of its kind's function and two ``subject_to`` (its equality rows, and its inequality rows
within bounds that are functions of the parameters).

Nothing of the item, the scene or the limits is a number in these rows: what differs from
grasp to grasp is the parameter vector :data:`PARAMETERS` (the same for every knot) and each
knot's motion and interval, :func:`knot_data`. One built problem then serves every grasp of
its structure (:class:`hashi_plan.planner.Planner`). The solutions are those of rows written
with the numbers in them: over the grape, sushi roll, cooked scallop, salmon sashimi, small
shrimp, broccoli, potsticker and edamame, the same iterations and states within 3e-9.

The rows themselves are the grasp's, documented in :mod:`hashi_plan.primitives.grasp.problem`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.primitives.core.contact import friction_pyramid
from hashi_plan.primitives.core.parameters import ParameterLayout
from hashi_plan.primitives.core.rows import Rows
from hashi_plan.primitives.core.stick_rows import LoadLimits, load_rows, pose_rows

#: Layout of the per-knot numbers (:func:`knot_data`): the gripper-to-world rotation
#: (column-major), the apparent gravity in the gripper frame (of the gripper's point at the
#: item's centre: the rods'), the Euler term :math:`I\alpha + \omega\times I\omega`, the
#: gripper's world height, the knot's quadrature weight, the interval to the next knot, and
#: the item's apparent gravity in the gripper frame (the rods' once it moves with the
#: gripper; gravity alone while it rests and the arm moves).
DATA = {"r_wg": slice(0, 9), "g_eff": slice(9, 12), "euler": slice(12, 15), "item_g": slice(18, 21)}
DATA_BASE_Z, DATA_WEIGHT, DATA_DT = 15, 16, 17
N_DATA = 21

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
#: The weights of the grasp's objective
#: (:class:`~hashi_plan.primitives.grasp.options.GraspOptions`).
WEIGHTS = ("squeeze", "tangential", "torsion", "rate", "force_rate")
#: Shaft-clearance points of the grasp
#: (:func:`~hashi_plan.primitives.grasp.parameters.grasp_shaft_heights`).
SHAFT_POINTS = 3

#: What varies between grasps of one structure, all SI units in the gripper frame G: the
#: state at knot 0 and the support force of the item at rest [N]; contact 0's pinned last load
#: (normal force [N], torsion [N m]; unused unless the structure pins it); the unit grasp line
#: from stick 0's contact to stick 1's and the item's extent from its centre toward each stick
#: [m]; the centre of mass [m]; each shaft point's distance above the tip [m] and the rod's
#: bending profile there; the contacts', their torsional and the support's friction
#: coefficients over the margin; a contact's series compliance (item dent and rod bending)
#: [m/N], the item's and the rod tip's stiffness [N/m]; the lowest world height of a tip
#: centre [m]; the least (once lifted) and most normal force [N]; the enforced sensor, servo
#: and leadscrew limits [N, N m, N m, rad/s, N, m/s]; the sock's and the rod's radius, the
#: item's height [m] and mass [kg]; the objective's weights; and per contact its point on the
#: item, its frame (t1, t2, n) as the columns of a 3x3 matrix, and the tip's centre touching
#: and at the end of the approach [m]. A container's (unused without one): its rim's world
#: height, the margin kept from it, the sticks' length (pivot to tip), its centre from the
#: gripper's origin (world x and y, the same at every knot it holds at) and its inner half size
#: less the margin [m]. A rack's (likewise): its slot's centre across it from the gripper's
#: origin (world y), the slot's half width less the margin, its floor plus the margin [m]. A
#: shelf's (likewise, :func:`shelf_rows`): the contact's distance up the rod from the tip,
#: its series compliance (item dent and the rod's bending there) [m/N], the item's extent
#: from its centre toward the tips along the gripper's z, and the distance from the tip up
#: the rod to the item's near side [m], and the gripper's world height when its take-up
#: starts [m].
PARAMETERS = ParameterLayout(
    (
        ("start", NX),
        ("resting", 3),
        ("end_load", 2),
        ("line", 3),
        ("half_width", 2),
        ("com", 3),
        ("shaft_distance", SHAFT_POINTS),
        ("shaft_profile", SHAFT_POINTS),
        *(
            (name, 1)
            for name in (
                "mu",
                "mu_t",
                "mu_s",
                "compliance",
                "contact_stiffness",
                "rod_stiffness",
                "lowest_tip",
                "min_squeeze",
                "damage_force",
                "sensor_force_bound",
                "sensor_torque_bound",
                "horn_torque",
                "horn_speed",
                "platform_force",
                "platform_speed",
                "sock_radius",
                "stick_radius",
                "item_height",
                "mass",
                "rim",
                "container_margin",
                "stick_length",
                "shelf_along",
                "shelf_compliance",
                "shelf_reach",
                "shelf_near",
                "shelf_base_z",
            )
        ),
        ("container_centre", 2),
        ("container_room", 2),
        ("rack_centre", 1),
        ("rack_band", 1),
        ("rack_floor", 1),
        *((f"w_{name}", 1) for name in WEIGHTS),
        *(
            (f"{part}{stick}", size)
            for stick in (0, 1)
            for part, size in (("point", 3), ("basis", 9), ("touch", 3), ("pre", 3))
        ),
    )
)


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
        contained: in or over a container: the sticks keep clear of its walls and rim.
        racked: by a rack: the sticks keep inside its slot and over its floor.
        shelf: stick 0 carries the item on its shaft (the lift, :func:`shelf_rows`).
        below: a shelf still under the item's lower face (the approach, to the pre-grasp).
        taking_up: a shelf taking up the item's load, the arm raising the gripper while the
            item still rests on the rack.
    """

    first: bool
    last: bool
    pre: bool
    touch: bool
    pressing: bool
    lifted: bool
    end_load: bool
    contained: bool = False
    racked: bool = False
    shelf: bool = False
    below: bool = False
    taking_up: bool = False


@dataclass(frozen=True)
class KnotRows:
    """A kind of knot's rows: ``function(x, u, relax, data, p) -> (equalities, inequalities,
    cost)``, the equalities held at zero and the inequalities within ``bounds(p) -> (lower,
    upper)``; ``p`` in the layout of :data:`PARAMETERS`."""

    function: ca.Function
    bounds: ca.Function


def knot_data(
    r_wg, g_eff, euler, base_z: float, weight: float, dt: float, item_g=None
) -> np.ndarray:
    """Knot ``k``'s numbers in the layout of :data:`DATA` (``dt`` 0 at the last knot;
    ``item_g`` by default ``g_eff``)."""
    data = np.zeros(N_DATA)
    data[DATA["r_wg"]] = np.asarray(r_wg).ravel(order="F")
    data[DATA["g_eff"]] = g_eff
    data[DATA["item_g"]] = g_eff if item_g is None else item_g
    data[DATA["euler"]] = euler
    data[DATA_BASE_Z], data[DATA_WEIGHT], data[DATA_DT] = base_z, weight, dt
    return data


def build_knot_rows(
    stick_functions: tuple,
    ranges: tuple,
    kind: KnotKind,
    slack_families: tuple[str, ...],
    *,
    elastic: bool,
) -> KnotRows:
    """The rows of a ``kind`` of knot, every number that varies between grasps a parameter.

    Args:
        stick_functions: both sticks' models
            (:func:`~hashi_plan.primitives.core.stick_model.stick_function`).
        ranges: both sticks' :func:`~hashi_plan.robot.limits.joint_ranges`.
        kind: which rows the knot has.
        slack_families: the elastic problem's limit families (the ``relax`` input's rows).
        elastic: relax the load limits by those slacks.
    """
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NX)
    relax_in = ca.SX.sym("relax", len(slack_families))
    data = ca.SX.sym("data", N_DATA)
    p = ca.SX.sym("p", PARAMETERS.size)
    q = PARAMETERS.symbols(p)
    relax = dict(zip(slack_families, ca.vertsplit(relax_in), strict=True))
    r_wg = ca.reshape(data[DATA["r_wg"]], 3, 3)
    g_eff = data[DATA["g_eff"]]
    rows = Rows()
    cost = 0
    if not kind.last:
        cost += data[DATA_DT] * (
            q["w_rate"] * ca.sumsqr(u[:6]) + q["w_force_rate"] * ca.sumsqr(u[6:])
        )
    if kind.first:
        rows.equal(x, q["start"])
    loads = LoadLimits(
        q["sensor_force_bound"], q["sensor_torque_bound"], q["horn_torque"], q["platform_force"]
    )
    total_force, total_moment, tips = 0, 0, []
    # a shelf does not press in: the item settles onto it, by its dent and the rod's bending
    # there, and the other stick follows the item down
    shelf_normal = ca.reshape(q["basis0"], 3, 3)[:, 2]
    settle = -x[FORCE[0]][2] * q["shelf_compliance"] * shelf_normal if kind.shelf else 0
    for stick in (0, 1):
        on_shelf = kind.shelf and stick == 0
        xi = x[STICK[stick]]
        f_local, tn = x[FORCE[stick]], x[TORSION[stick]]
        basis = ca.reshape(q[f"basis{stick}"], 3, 3)  # contact frame (t1, t2, n) in G
        normal = basis[:, 2]
        f_g = basis @ f_local
        rates = ca.DM.zeros(3) if kind.last else u[STICK[stick]]
        inputs = (xi, rates, f_g, tn, normal, g_eff) + ((q["shelf_along"],) if on_shelf else ())
        tip, _, _, wrench, theta, margins, rate, torque, pforce, axis, *_ = stick_functions[stick](
            *inputs
        )
        tips.append(tip)
        pose_rows(rows, ranges[stick], xi[0], theta, margins)
        tip_z_world = data[DATA_BASE_Z] + r_wg[2, :] @ tip
        rows.at_least(tip_z_world, q["lowest_tip"])
        dent = f_local[2] / q["contact_stiffness"]
        if on_shelf:
            shelf_rows(rows, q, tip, axis, kind, relax)
        else:
            centre = q["com"] + settle if kind.shelf else q["com"]  # the item settled
            shaft_rows(rows, q, tip, axis, stick, f_local[2], relax, centre)
        if kind.contained:
            container_rows(rows, q, tip, axis, r_wg, data[DATA_BASE_Z], relax)
        if kind.racked:
            rack_rows(rows, q, tip, axis, r_wg, data[DATA_BASE_Z], relax)
        if kind.pre:
            rows.equal(tip, q[f"pre{stick}"])
        contact_rows(rows, q, data, kind, stick, (tip, axis, f_local, tn), settle, relax)
        if kind.pressing:
            # Load limits. Untouched, the stick carries only its rod's weight (70 mN, 0.2 mN m
            # at the sensor) and nothing loads the servos: these rows could not bind there, so
            # they are left out.
            load_rows(
                rows,
                loads,
                wrench=wrench,
                servo_torque=torque,
                platform_force=pforce,
                relax=relax if elastic else None,
            )
        if not kind.last:
            rows.within(-q["horn_speed"], rate, q["horn_speed"])
            rows.within(-q["platform_speed"], rates[0], q["platform_speed"])
        total_force = total_force + f_g
        # The force acts on the item where its surface is dented to: point + (n / k) normal.
        lever = q[f"point{stick}"] - q["com"] + dent * normal
        total_moment = total_moment + ca.cross(lever, f_g) + tn * normal
        tangential = f_local[0] ** 2 + f_local[1] ** 2
        cost += data[DATA_WEIGHT] * (
            q["w_squeeze"] * f_local[2] ** 2
            + q["w_torsion"] * tn**2
            + q["w_tangential"] * tangential
        )
    rows.at_least(ca.dot(q["line"], tips[1] - tips[0]), 2 * q["sock_radius"])
    item_rows(rows, q, x, data, kind, (total_force, total_moment))
    eq, ineq, lower, upper = rows.stacked(ca.SX(0, 1))
    function = ca.Function(
        "grasp_knot",
        [x, u, relax_in, data, p],
        [eq, ineq, cost],
        ["x", "u", "relax", "data", "p"],
        ["eq", "ineq", "cost"],
    )
    bounds = ca.Function("grasp_knot_bounds", [p], [lower, upper], ["p"], ["lower", "upper"])
    return KnotRows(function, bounds)


def contact_rows(
    rows: Rows, q: dict, data, kind: KnotKind, stick: int, at: tuple, settle, relax: dict
) -> None:
    r"""A stick's contact rows at a knot, ``at = (tip, axis, f_local, tn)``: touching with no
    force (and a shelf until the arm takes up the item's load); pressing, the commanded tip
    pushed in by the item's dent and the rod's bending, :math:`p = t + f_n c\,n` (and by the
    item ``settle``-d onto a shelf), the force in the cones, the least squeeze once lifted,
    the damage force; a shelf stays where it touched, its load the arm's rise over its
    compliance while the item rests, and the item no lower than it rested after."""
    tip, axis, f_local, tn = at
    on_shelf = kind.shelf and stick == 0
    basis = ca.reshape(q[f"basis{stick}"], 3, 3)
    normal = basis[:, 2]
    fn = f_local[2]
    held, target = tip, q[f"touch{stick}"]
    if on_shelf:  # the rod's point at the contact, the rod along z when touching
        along = q["shelf_along"]
        held, target = tip - along * axis, target - along * ca.DM([0.0, 0.0, 1.0])
    # a shelf carries nothing until the arm takes up the item's load: the item rests on the
    # rails beside it, at its height, and cannot settle onto it
    waiting = on_shelf and kind.pressing and not (kind.lifted or kind.taking_up)
    if kind.touch or waiting:
        # Touching with no force yet; the cones below degenerate at f = 0, so the squeeze
        # only starts at the next knot.
        rows.equal(held, target)
        rows.equal(ca.vertcat(f_local, tn))
    elif kind.pressing:
        press = 0 if on_shelf else fn * q["compliance"] * normal + settle
        rows.equal(held, target + press)
        rows.at_least(fn, q["min_squeeze"] if kind.lifted else 0.0)
        rows.at_most(friction_pyramid() @ f_local[:2] - q["mu"] * fn, 0.0)
        rows.at_least(tn + q["mu_t"] * fn, 0.0)
        rows.at_most(tn - q["mu_t"] * fn, 0.0)
        rows.at_most(fn - relax["damage force"], q["damage_force"])
        if on_shelf:  # the item no lower than it rested: it dents as the arm rises
            rise = data[DATA_BASE_Z] - q["shelf_base_z"]
            if kind.taking_up:
                rows.equal(fn * q["shelf_compliance"] - rise)
            else:
                rows.at_least(rise - fn * q["shelf_compliance"], 0.0)
    elif not kind.first:  # knot 0 is fixed whole by the start rows
        rows.equal(ca.vertcat(f_local, tn))


def item_rows(rows: Rows, q: dict, x, data, kind: KnotKind, total: tuple) -> None:
    """The support's and the item's rows at a knot, ``total = (force, moment)`` of the
    sticks on the item (gripper frame, about its centre): untouched, the support carries its
    weight; pressing, the support's force in its cone (nothing once lifted) and the item's
    Newton-Euler with it, and a pinned last load where another plan takes over."""
    fs = x[SUPPORT]
    r_wg = ca.reshape(data[DATA["r_wg"]], 3, 3)
    if not kind.pressing:
        # Untouched (or touching, no force yet), the item rests: the support carries its
        # weight. (Newton-Euler would say the same with a moment row that reads 0 = 0, which
        # solvers that need full-rank equality Jacobians, like FATROP, do not accept.)
        if not kind.first:
            rows.equal(fs, q["resting"])
        return
    if kind.lifted:
        rows.equal(fs)
    else:
        rows.at_least(fs[2], 0.0)
        rows.at_most(friction_pyramid() @ fs[:2] - q["mu_s"] * fs[2], 0.0)
    fs_g = r_wg.T @ fs
    below = r_wg.T @ ca.vertcat(0.0, 0.0, -0.5 * q["item_height"])  # support point - COM
    rows.equal(total[0] + fs_g, -q["mass"] * data[DATA["item_g"]])
    rows.equal(total[1] + ca.cross(below, fs_g), data[DATA["euler"]])
    if kind.end_load:
        rows.equal(ca.vertcat(x[FORCE[0]][2], x[TORSION[0]]), q["end_load"])


def shaft_rows(rows: Rows, q: dict, tip, axis, stick: int, fn, relax: dict, centre) -> None:
    """The shaft above the sock stays outside the item's extent along the grasp line from its
    ``centre`` (where the item is, gripper frame), over the item's height; the item is dented
    by the sock's penetration ``fn / k_item`` there, and the real rod is bent back from the
    commanded one by the cantilever profile of its tip deflection ``fn / k_rod``."""
    side = -1.0 if stick == 0 else 1.0
    dent, bend = fn / q["contact_stiffness"], fn / q["rod_stiffness"]
    for point in range(SHAFT_POINTS):
        dist, profile = q["shaft_distance"][point], q["shaft_profile"][point]
        reach = side * ca.dot(q["line"], tip - dist * axis - centre)
        needed = q["half_width"][stick] + q["stick_radius"] - dent - bend * profile
        rows.at_least(reach - needed + relax["shaft clearance"], 0.0)


def shelf_rows(rows: Rows, q: dict, tip, axis, kind: KnotKind, relax: dict) -> None:
    r"""A shelf's rows (stick 0 carrying the item on its shaft), :math:`n` its contact's
    normal (up into the item), :math:`p` the contact point on the item's lower face, :math:`s`
    the contact's distance up the rod and :math:`s_{near}` the item's near side's:

    - under the item until the pre-grasp: the sock under the face's plane,
      :math:`n\cdot(p_{tip} - p) \le -r_s`, and the rod where it passes the near side,
      :math:`n\cdot(p_{tip} - s_{near} u - p) \le -r_r` (the rod between is too: the
      distance is linear along it, and the item lies above its face's plane, being convex);
    - then, closing: the sock past the item's far side along the sticks,
      :math:`(p_{tip} - c)_z \ge e_z + r_s`, and the rod under the face at both ends;
    - touching and pressing: the rod parallel to the face, :math:`u \cdot n = 0` (a line
      contact), its point at the contact pinned by the caller.
    """
    normal = ca.reshape(q["basis0"], 3, 3)[:, 2]
    point = q["point0"]
    give = relax["shaft clearance"]
    near = tip - q["shelf_near"] * axis
    if kind.touch or kind.pressing:
        rows.equal(ca.dot(axis, normal))
    elif kind.below:
        rows.at_most(ca.dot(normal, tip - point) + q["sock_radius"] - give, 0.0)
        rows.at_most(ca.dot(normal, near - point) + q["stick_radius"] - give, 0.0)
    else:
        rows.at_least(tip[2] - q["com"][2] - q["shelf_reach"] - q["sock_radius"] + give, 0.0)
        rows.at_most(ca.dot(normal, tip - point) + q["stick_radius"] - give, 0.0)
        rows.at_most(ca.dot(normal, near - point) + q["stick_radius"] - give, 0.0)


def container_rows(rows: Rows, q: dict, tip, axis, r_wg, base_z, relax: dict) -> None:
    r"""A stick's rows against a container's walls and rim (:mod:`~hashi_plan.container`,
    whose :func:`~hashi_plan.container.wall_margins` is their NumPy twin): the sock inside the
    walls, the rod where it crosses the rim's plane inside them by :math:`r_r / |u_z|`, the
    pivot over the rim."""
    tip_w, axis_w = r_wg @ tip, r_wg @ axis  # from the gripper's origin, world axes
    tip_z = base_z + tip_w[2]
    offset = tip_w[:2] - q["container_centre"]
    room = q["container_room"]
    give = relax["container clearance"]
    sock_room = room - q["sock_radius"]
    rows.at_least(sock_room - offset + give, 0.0)
    rows.at_least(sock_room + offset + give, 0.0)
    depth = ca.fmax(0.0, (tip_z - q["rim"]) / axis_w[2])
    crossing = offset - depth * axis_w[:2]
    rod_room = room - q["stick_radius"] / ca.fabs(axis_w[2])
    rows.at_least(rod_room - crossing + give, 0.0)
    rows.at_least(rod_room + crossing + give, 0.0)
    pivot_z = tip_z - q["stick_length"] * axis_w[2]
    rows.at_least(pivot_z - q["rim"] - q["container_margin"] + give, 0.0)


def rack_rows(rows: Rows, q: dict, tip, axis, r_wg, base_z, relax: dict) -> None:
    r"""A stick's rows against a rack's rails and floor (:mod:`~hashi_plan.rack`, whose
    :func:`~hashi_plan.rack.rack_margins` is their NumPy twin): the sock at the tip and the rod
    at the pivot inside the slot's band, both over the floor."""
    tip_w = r_wg @ tip  # from the gripper's origin, world axes
    pivot_w = r_wg @ (tip - q["stick_length"] * axis)
    give = relax["rack clearance"]
    for point, radius in ((tip_w, q["sock_radius"]), (pivot_w, q["stick_radius"])):
        across = point[1] - q["rack_centre"]
        room = q["rack_band"] - radius
        rows.at_least(room - across + give, 0.0)
        rows.at_least(room + across + give, 0.0)
        rows.at_least(base_z + point[2] - radius - q["rack_floor"] + give, 0.0)
