r"""The roll problem: turn a held item about an axis across the grasp by rolling it between the
socks, with no slip at either contact.

It starts from a grasp plan's last knot (the item held in the air, the arm at rest) and works in
the gripper frame G: ``x`` is the grasp axis (stick 0 toward stick 1), ``z`` runs along the
sticks toward the tips. The roll axis ``a`` is ``G y`` (the tips move in opposite directions
along the sticks) or ``G z`` (they move in opposite horizontal directions).

Decision variables at knot k: the stick states :math:`x_k` and their rates, the item's
centre :math:`p_k`, each contact's surface coordinates :math:`s_{i,k}` on the item
(:mod:`hashi_plan.primitives.roll.surface`: exact for spheres, ellipsoids, cylinders and capsules),
and each contact force :math:`f_{i,k}` (on the item, G).

The item turns about ``a`` by :math:`\theta(t) = \Theta\,(10\tau^3 - 15\tau^4 + 6\tau^5)`,
:math:`\tau = t/T` (minimum jerk: at rest at both ends), so its orientation is
:math:`R_k = \mathrm{Rot}(a, \theta_k) R_0`; :math:`\Theta` is the commanded angle.

Constraints:

- contact: the item's surface point :math:`c = p + R u(s)`, inward normal :math:`\nu = -R\,n(s)`;
  the force acts at the dented point :math:`c + (f_n / k_{item})\nu`, and the commanded tip is
  :math:`c - r\nu + f_n (1/k_{item} + 1/k_{rod})\nu` (as in the grasp: position servos squeeze
  through the item's dent and the rod's bending), :math:`f_n = f\cdot\nu`;
- rolling, no slip, per interval: the material points at the contact move alike on the item,
  :math:`\Delta p + \Delta R\,\bar u`, and on the sock, :math:`\Delta o + \Delta S\,\bar v`
  (``o`` the sock centre, ``S`` the rod's rotation, ``v`` the contact in the rod's frame; bars
  are interval means), in both tangent directions :math:`a\times\bar\nu` and
  :math:`\bar\nu\times(a\times\bar\nu)`: the midpoint rule, second order in the step;
- item Newton-Euler at every knot (G is at rest): :math:`\sum f = m(\ddot p - g_G)`,
  :math:`\sum (c_i - p)\times f_i = I\ddot\theta a + \dot\theta^2 a\times I a` with
  :math:`I = R I_0 R^T` and central differences (at rest at both ends);
- friction: the smooth cone :math:`\lVert f_t\rVert \le (\mu/s) f_n`, and
  :math:`f_{min} \le f_n \le` the damage force; each sock a soft finger, its moment
  :math:`\tau_i` about the normal in the static cone :math:`|\tau_i| \le (\mu_t/s) f_n` (the
  item turns about ``a``, across the normals). Without it the moment balance about the line
  through the contacts would involve no force at all, a row that is all but dependent, which
  costs IPOPT many regularised factorisations;
- spin about the line through the contacts: the rods turn as they move, and a sock spinning
  about its normal drags the item with it; the two drags cancel when the rods spin in opposite
  senses, so their common spin relative to the item, :math:`\tfrac12[(w_0 - w)\cdot\nu_0 -
  (w_1 - w)\cdot\nu_1]` over each interval, keeps within ``max_drill_rate`` (``w_i`` the
  rod's turn over the interval, ``w`` the item's, as rates: ``_common_spin``);
- every limit of the grasp: sensor force and torque per axis (``sensor_margin`` inside), servo
  ranges, speeds and torques, platform travel, speed and force; the socks apart; the shafts
  (2 and 4 sock radii above the tip) clear of the item by their radius, less the dent and the
  rod's bending there (:meth:`~hashi_plan.primitives.roll.surface.RollingSurface.clearance`).

Objective: :math:`\sum_k \Delta t\,[w_n f_n^2 + w_t \lVert f_t\rVert^2 + w_\tau
(\tau/\mu_t)^2 + w_v \lVert\dot x\rVert^2 + w_c \lVert p - p_0\rVert^2]`: gentle, smooth,
and the item kept where it was held.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, LimitError, PlanningError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.clearance import shaft_allowance
from hashi_plan.primitives.core.contact import PYRAMID_FACES
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.core.rows import Rows
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.primitives.core.stick_model import stick_function, tree_coordinates
from hashi_plan.primitives.core.stick_rows import LoadLimits, load_rows, pose_rows
from hashi_plan.primitives.grasp.problem import GraspOptions
from hashi_plan.primitives.roll.layout import LAYOUTS, KnotView, RollVariables
from hashi_plan.primitives.roll.surface import RollingSurface, rolling_surface
from hashi_plan.robot.geometry import in_hand_shaft_points, tip_bending_stiffness
from hashi_plan.robot.limits import (
    joint_ranges,
    sensor_bounds,
    usable_limits,
)
from hashi_plan.robot.model import Robot

AXES = {"y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


@dataclass(frozen=True)
class RollOptions:
    """Options of the roll problem (SI units).

    Attributes:
        duration: time for the stroke [s]; dt: knot spacing [s].
        friction_margin: safety factor on the sock friction (>= 1).
        min_normal_force: least normal force at each contact while rolling [N].
        weights: ``squeeze`` and ``tangential`` [1/(N^2 s)]; ``torsion`` [1/(N^2 s)] on each
            torsion over the torsional friction length, tau / mu_t (ten times the tangential
            weight: the cooked scallop's 90 degree roll then took 75-95 IPOPT iterations, not
            180, when a false shaft limit held its stroke to 101 degrees); ``rate`` [s] on the
            stick rates squared; ``centre`` [1/(m^2 s)] on the item's drift from where it
            was held.
        grasp: options of the grasp computed when none is given.
        solver: ``"ipopt"`` or ``"fatrop"``; each gets the variables in the layout it needs
            (:mod:`hashi_plan.primitives.roll.layout`), the rows are the same.
        max_strokes: most strokes a turn about z beyond one stroke may take (put down and
            grasped again between strokes); 1 refuses such turns instead.
        put_down: after the turn, set the item down where it is and let go (about z only,
            where the contacts stay level): the last stroke ends inside the put-down grasp's
            rows, and the plan goes on with that grasp played backwards (lower, release,
            open, retreat). A grasp, a roll and a put-down in one plan.
        max_iterations: solver iteration limit.
        max_tip_speed: fastest a tip may move in the gripper frame [m/s]. The rows hold at
            the knots only; between them the servo stream interpolates the joints linearly,
            which takes a tip off its planned path by about d^2 / (8 rho) for a step d
            (rho = 0.11 m measured). Unbounded, strokes near their reach carried the item
            around at 0.5 m/s (49 mm steps, 2.7 mm off the path between knots, ten times the
            squeeze's dent) and dropped it in MuJoCo; strokes that held moved the tips at
            26-39 mm/s (the cooked scallop's 90 and 135 degrees). At 0.05 m/s and 0.1 s knots
            a tip is 28 um off its path at most.
        max_drill_rate: fastest the socks may spin together about the line through the
            contacts, relative to the item [rad/s] (:func:`_common_spin`). Each sock's
            torsional friction drags the item about its normal as the sock spins; rods swung
            apart (a roll about z) drill the two contacts in opposite senses and the drags
            cancel, but a common spin turns the item with the rods about the line, which no
            point contact resists. Unbounded, the grape's 60 degrees about y turned both rods
            10 degrees about that line (0.09 rad/s on average), and MuJoCo's grape followed
            them and ended 11.4 degrees off the plan; bounded, that stroke is refused (reach
            56 degrees) and 56 holds (0.9 degrees). 0.05 rad/s, at most 5.7 degrees over a
            2 s stroke: at 0.03 the grape's 60 degrees about z plans to its sensor torque
            limit and reads 3 % over in MuJoCo; at 0.05 it holds (4.4 degrees off).
        sensor_margin: share of each sensor limit (force and torque, per axis) the stroke
            keeps clear of. A stroke near its reach rides the torque limit for many knots,
            and MuJoCo's filtered sensors, which see the dynamics the planner leaves out, read
            above the planned wrench there: the cooked scallop's 154.5 degrees about z (reach
            155.5), planned to the limit, read 2 % over it, and planned 2 % inside, 0.8 %
            over; 4 % inside, it holds. Far from the reach the wrenches stay well inside.
        max_turn_rate: fastest the item may turn [rad/s], the peak of the minimum-jerk law,
            ``15/8 angle / duration``: a longer turn takes more strokes (about z) or is
            refused (:func:`largest_stroke`). The cooked scallop's 157 degrees in one 2 s
            stroke (2.6 rad/s) ended 10.5 degrees off the plan in MuJoCo (and 12.5 with the
            common spin bounded to 0.02 rad/s), in 3 s 5.6; its 135 degrees (2.2 rad/s) end
            4.2 off in 2 s and in 3 s alike.
    """

    duration: float = 2.0
    dt: float = 0.1
    friction_margin: float = 2.0
    min_normal_force: float = 0.05
    weights: dict[str, float] = field(
        default_factory=lambda: {
            "squeeze": 1.0,
            "tangential": 0.1,
            "torsion": 1.0,
            "rate": 1e-2,
            "centre": 1e3,
        }
    )
    grasp: GraspOptions = field(default_factory=GraspOptions)
    solver: str = "ipopt"
    max_iterations: int = 300
    max_strokes: int = 4
    put_down: bool = False
    max_tip_speed: float = 0.05
    max_drill_rate: float = 0.05
    sensor_margin: float = 0.04
    max_turn_rate: float = 2.3


def largest_stroke(options: RollOptions) -> float:
    """The largest turn [rad] one stroke of ``options.duration`` may take at
    ``options.max_turn_rate`` (the minimum-jerk law peaks at 15/8 of the mean rate)."""
    return options.max_turn_rate * options.duration * 8.0 / 15.0


@dataclass
class RollProblem:
    """The built roll NLP and handles to its variables (one entry per knot; ``theta`` holds
    the prescribed turn [rad] at each knot, ``angle`` the whole turn; ``torsion`` each
    contact's torsion over the item's torsional friction length, ``tau / mu_t`` [N];
    ``variables`` the layout they are views of; ``wrench`` each stick's predicted sensor
    wrench, force [N] and torque [N m] in the sensor frame, the expressions the sensor limits
    bound; ``angle_parameter`` the turn's ``Opti`` parameter when it is one, and then
    ``angle`` and ``theta`` are expressions of it)."""

    opti: ca.Opti
    times: np.ndarray
    axis: np.ndarray
    surface: RollingSurface
    start: dict
    x: list
    theta: list
    centre: list
    coords: list
    force: list
    angle: float
    torsion: list
    variables: RollVariables
    wrench: list
    angle_parameter: ca.MX | None = None


def held_state(robot: Robot, grasp: Plan) -> dict:
    """The grasp plan's last knot in the gripper frame: what the roll starts from."""
    r_wg = Rotation.from_quat(grasp.base_quaternion[-1], scalar_first=True).as_matrix()
    b = grasp.base_position[-1]
    to_g = lambda w: r_wg.T @ (np.asarray(w) - b)  # noqa: E731
    r_gi = r_wg.T @ Rotation.from_quat(grasp.object_quaternion[-1], scalar_first=True).as_matrix()
    centre = to_g(grasp.object_position[-1])
    return {
        "r_wg": r_wg,
        "base": b,
        "r_gi": r_gi,
        "centre": centre,
        "surface": [r_gi.T @ (to_g(s.contact_surface_point[-1]) - centre) for s in grasp.sticks],
        "force": [r_wg.T @ s.contact_force[-1] for s in grasp.sticks],
        "torsion": [float(s.contact_torsion[-1]) for s in grasp.sticks],
        "x": [tree_coordinates(robot, k, grasp.sticks[k].joints[-1]) for k in (0, 1)],
        "gravity": r_wg.T @ GRAVITY,
    }


def _rot(axis: np.ndarray, angle):
    """Rodrigues' rotation about a fixed unit ``axis`` by a symbolic ``angle``."""
    k = ca.DM(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]))
    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)


def build_roll(
    robot: Robot,
    item: Item,
    grasp: Plan,
    angle: float,
    axis: str,
    options: RollOptions | None = None,
    *,
    put_down: bool = False,
    variable_angle: bool = False,
) -> RollProblem:
    r"""Build the roll NLP (see the module docstring); nothing is solved.

    Args:
        angle: the turn [rad].
        axis: ``"y"`` or ``"z"`` of the gripper frame.
        put_down: a grasp takes the last knot over to put the item down (a multi-stroke
            roll, :mod:`hashi_plan.primitives.roll.strokes`): there the force keeps inside that
            grasp's polyhedral cone (the smooth cone of :math:`\mu\cos(\pi/8)`, inscribed in it) and
            at least its ``min_squeeze``.
        variable_angle: make the turn an ``Opti`` parameter (``angle_parameter``), set to
            ``angle``: :func:`aim_roll` re-aims the built problem, and its solver, once set
            up, solves every turn without being built again (:func:`reachable_angle`'s
            bisection). The problem is the same as one built for that turn.

    Raises:
        InputError: an unknown axis or bad options.
        PlanningError: the item cannot roll about that axis.
    """
    options = options or RollOptions()
    if axis not in AXES:
        raise InputError(f"roll axis must be one of {tuple(AXES)} (gripper frame), got {axis!r}")
    check_roll_options(options)
    a = AXES[axis]
    start = held_state(robot, grasp)
    surface = rolling_surface(item, start["r_gi"].T @ a)
    g = robot.geometry
    fns = [stick_function(robot, 0), stick_function(robot, 1)]
    usable = usable_limits(robot, options.grasp)
    mu = item.friction / options.friction_margin
    k_rod = tip_bending_stiffness(g)
    compliance = 1.0 / item.contact_stiffness + 1.0 / k_rod
    shaft_points = in_hand_shaft_points(g)
    force_bound, torque_bound = sensor_bounds(robot, options.grasp.sensor_limit)
    keep = 1.0 - options.sensor_margin  # a stroke keeps this share of the sensor limits
    loads = LoadLimits(
        keep * force_bound, keep * torque_bound, usable["horn_torque"], usable["platform_force"]
    )
    n_knots = round(options.duration / options.dt) + 1
    dt = options.duration / (n_knots - 1)
    times = np.arange(n_knots) * dt
    w = options.weights
    gravity = ca.DM(start["gravity"])

    opti = ca.Opti()
    staged = options.solver == "fatrop"
    layout = RollVariables(opti, n_knots, surface.size, dt, staged=staged)
    knots = [layout.knot(k) for k in range(n_knots)]
    final = float(angle)
    parameter = None
    if variable_angle:
        parameter = opti.parameter()
        opti.set_value(parameter, final)
        final = parameter
    # the turn follows a minimum-jerk time law: smooth, at rest at both ends
    ramp, ramp_rate, ramp_spin = min_jerk(times / times[-1], times[-1])
    th = [final * float(r) for r in ramp]
    rotations = [_rot(a, t) @ ca.DM(start["r_gi"]) for t in th]
    # each torsion is the force it equals over the soft finger's patch, tau / mu_t [N]: the
    # moments themselves are some 1e-4 N m, badly scaled next to the forces and metres
    patch = item.torsional_friction
    s0 = [surface.coordinates(u) for u in start["surface"]]
    for knot in knots:
        for i in (0, 1):
            opti.set_initial(knot.torsion[i], start["torsion"][i] / patch)

    def contact(knot: KnotView, k: int, i: int):
        """Contact ``i``'s surface point (item frame), inward normal, normal force, the
        dented point where the force acts, and the sock centre (of the bent rod), G."""
        u, n_out = surface.point(knot.coords[i])
        normal = -(rotations[k] @ n_out)
        fn = ca.dot(knot.force[i], normal)
        point = knot.centre + rotations[k] @ u
        dented = point + fn / item.contact_stiffness * normal
        return u, normal, fn, point, dented, dented - g.sock_radius * normal

    # each knot's stick rates, and per stick its contact geometry and stick model:
    # (contact(), stick outputs)
    knot_rates = [layout.stick_rates(k) for k in range(n_knots)]
    models = []
    for k, knot in enumerate(knots):
        rates, model = knot_rates[k], []
        for i in (0, 1):
            geometry = contact(knot, k, i)
            x = knot.x[3 * i : 3 * i + 3]
            tau = patch * knot.torsion[i]  # the sock's torsion loads the sensor and servos too
            out = fns[i](x, rates[3 * i : 3 * i + 3], knot.force[i], tau, geometry[1], gravity)
            model.append((geometry, out))
        models.append(model)

    def next_geometry(k: int, i: int):
        """Contact ``i``'s (surface point, normal, sock centre, sensor rotation) at knot
        ``k + 1``, as stage ``k``'s rows may use them."""
        if not staged:
            (u, normal, _, _, _, centre), out = models[k + 1][i]
            return u, normal, centre, out[10]
        knot = layout.next_knot(k)
        u, normal, _, _, _, centre = contact(knot, k + 1, i)
        zero = ca.DM.zeros(3)
        rod = fns[i](knot.x[3 * i : 3 * i + 3], zero, zero, 0, zero, zero)[10]
        return u, normal, centre, rod

    def start_rows(rows: Rows) -> None:
        """Start held as the grasp left it, at rest."""
        knot = knots[0]
        rows.equal(knot.x, np.concatenate(start["x"]))
        rows.equal(knot.centre, start["centre"])
        for i in (0, 1):
            rows.equal(knot.coords[i], s0[i])
            rows.equal(knot.force[i], start["force"][i])
            rows.equal(knot.torsion[i], start["torsion"][i] / patch)
        rows.equal(layout.start_displacement())

    def end_rows(rows: Rows) -> None:
        """End at rest: a row of the stage before the last, on the last knot as that stage
        writes it (the last stage has no controls, and FATROP takes no more equality rows in
        a stage than it has unknowns)."""
        rows.equal(layout.end_displacement())

    # FATROP reads the rows stage by stage, so each is declared in its stage, the stage's gap
    # row first (both layouts alike: IPOPT's iterations are the same or within the round-off
    # scatter of a stroke near its reach: 106 against 112 for the cooked scallop's 90 degrees
    # when its stroke reached 101); a stage's other rows are collected and declared together
    # (:mod:`hashi_plan.primitives.core.rows`)
    cost = 0
    rows = Rows()
    for k, knot in enumerate(knots):
        last = k == n_knots - 1
        layout.begin_stage(k)
        if k == 0:
            start_rows(rows)
        stick_rates = knot_rates[k]
        total_force, total_moment, tips = 0, 0, []
        for i in (0, 1):
            s = knot.coords[i]
            (_, normal, fn, point, dented, _), out = models[k][i]
            if surface.size == 3:
                if k > 0:  # knot 0's coordinates are fixed: the row would repeat them
                    rows.equal(surface.equalities(s))
            else:
                bounded, lo, hi = surface.bounds(s)
                rows.within(lo[0], bounded, hi[0])
            f = knot.force[i]
            tip_cmd = point - g.sock_radius * normal + fn * compliance * normal
            x = knot.x[3 * i : 3 * i + 3]
            tip, wrench, theta, margins, servo_rate, torque, pforce, axis_g = (
                out[j] for j in (0, 3, 4, 5, 6, 7, 8, 9)
            )
            tips.append(tip)
            if not last:
                speed = usable["platform_speed"]
                rows.within(-speed, stick_rates[3 * i], speed)
                horn = usable["horn_speed"]
                rows.within(-horn, servo_rate, horn)
                rows.at_most(ca.sumsqr(out[12]), options.max_tip_speed**2)
            if k == 0:
                continue  # knot 0 is the grasp's last, fixed whole: its rows hold already
            rows.equal(tip, tip_cmd)
            pose_rows(rows, joint_ranges(robot.sticks[i]), x[0], theta, margins)
            load_rows(rows, loads, wrench=wrench, servo_torque=torque, platform_force=pforce)
            tangential = f - fn * normal
            rows.within(options.min_normal_force, fn, item.damage_force)
            handed = last and put_down  # the put-down grasp's cone and least squeeze
            cone = mu * np.cos(np.pi / PYRAMID_FACES) if handed else mu
            rows.at_most(ca.sumsqr(tangential) - (cone * fn) ** 2, 0.0)
            if handed:
                rows.at_least(fn, options.grasp.min_squeeze)
            rows.at_most(knot.torsion[i] - fn / options.friction_margin, 0.0)
            rows.at_most(-knot.torsion[i] - fn / options.friction_margin, 0.0)
            tau = patch * knot.torsion[i]
            # the shaft above the sock stays clear of the item by its radius, less the
            # grasp's allowances for the item's dent and the rod's bending
            for dist, profile in shaft_points:
                shaft = rotations[k].T @ (tip - dist * axis_g - knot.centre)
                allowance = shaft_allowance(fn, item.contact_stiffness, k_rod, profile)
                margin = g.stick_radius - allowance
                rows.at_least(surface.clearance(shaft, margin), 0.0)
            total_force = total_force + f
            total_moment = total_moment + ca.cross(dented - knot.centre, f) + tau * normal
            cost += dt * (
                w["squeeze"] * fn**2
                + w["tangential"] * ca.sumsqr(tangential)
                + w["torsion"] * knot.torsion[i] ** 2
            )
        cost += dt * w["rate"] * ca.sumsqr(stick_rates)
        rate = final * float(ramp_rate[k])  # the item's turn rate about a, exact
        if not last:
            ends = [next_geometry(k, i) for i in (0, 1)]  # (u, normal, centre, rod) at k + 1
            rods = [(models[k][i][1][10], ends[i][3]) for i in (0, 1)]
            normals = [(models[k][i][0][1], ends[i][1]) for i in (0, 1)]
            common = _common_spin(rods, normals, (rotations[k], rotations[k + 1]), dt)
            rows.within(-options.max_drill_rate, common, options.max_drill_rate)
        if k > 0:
            rows.at_least(ca.sumsqr(tips[1] - tips[0]), (2 * g.sock_radius) ** 2)
            inertia = rotations[k] @ ca.DM(np.diag(item.inertia)) @ rotations[k].T
            spin = final * float(ramp_spin[k])  # exact
            euler = inertia @ (spin * a) + rate**2 * ca.cross(ca.DM(a), inertia @ a)
            rows.equal(total_force, item.mass * (layout.acceleration(k) - gravity))
            rows.equal(total_moment, euler)
            cost += dt * w["centre"] * ca.sumsqr(knot.centre - start["centre"])
        if not last:
            # rolling without slip over the interval to the next knot (midpoint rule)
            centre_next = layout.next_knot(k).centre
            for i in (0, 1):
                (u0, nu0, _, _, _, o0), out = models[k][i]
                s0_rod = out[10]
                u1, nu1, o1, s1_rod = ends[i]
                nu = 0.5 * (nu0 + nu1)
                v0 = s0_rod.T @ (g.sock_radius * nu0)  # contact from the sock centre, rod frame
                v1 = s1_rod.T @ (g.sock_radius * nu1)
                on_item = (centre_next - knot.centre) + (rotations[k + 1] - rotations[k]) @ (
                    0.5 * (u0 + u1)
                )
                on_sock = (o1 - o0) + (s1_rod - s0_rod) @ (0.5 * (v0 + v1))
                t1 = ca.cross(ca.DM(a), nu)
                t1 = t1 / ca.norm_2(t1)
                t2 = ca.cross(nu, t1)
                slip = on_item - on_sock
                rows.equal(ca.dot(slip, t1))
                rows.equal(ca.dot(slip, t2))
        if k == n_knots - 2:
            end_rows(rows)
        rows.declare(opti)  # before the next stage's gap row
    opti.minimize(cost)
    _initial_guess(robot, opti, start, surface, a, times, angle, knots)
    layout.guess_controls()
    return RollProblem(
        opti,
        times,
        a,
        surface,
        start,
        [kn.x for kn in knots],
        th,
        [kn.centre for kn in knots],
        [kn.coords for kn in knots],
        [kn.force for kn in knots],
        final,
        [kn.torsion for kn in knots],
        layout,
        [tuple(out[3] for _, out in model) for model in models],
        parameter,
    )


def _common_spin(rods, normals, item, dt: float):
    r"""The socks' common spin about the line through the contacts, relative to the item, over
    one interval [rad/s]: half the difference of each sock's spin relative to the item about
    its inward normal (the two normals point along that line, opposite ways),

    .. math:: \tfrac12\,[(w_0 - w)\cdot\bar\nu_0 - (w_1 - w)\cdot\bar\nu_1],\qquad
        w_i = \frac{\mathrm{vee}(R_i' R_i^T)}{\Delta t},\ w = \frac{\mathrm{vee}(Q' Q^T)}{\Delta t},

    with :math:`R_i, R_i'` rod ``i``'s (sensor) rotations at the interval's ends, :math:`Q, Q'`
    the item's, :math:`\mathrm{vee}` the axial vector of a matrix's skew part (:math:`\sin
    \phi` times the axis of a turn by :math:`\phi`) and :math:`\bar\nu_i` the unit mean of the
    normals at the ends. Every term is a rotation the plan file records, so its checker
    recomputes the row exactly; the rods' rates at a knot against the item's exact rate there
    (as first written) differ by the item's change of rate over the interval, which a
    knot-to-knot check then read as 7-14 % over near a stroke's reach.

    Each sock's torsional friction drags the item about its normal as the sock spins
    relative to it. Spins in opposite senses (the rods swung apart, as a roll about z swings
    them) drill both contacts and their drags cancel; a common spin turns the item with the
    rods about the line, which no point contact resists.

    Args:
        rods: per rod, its rotations (G) at the interval's start and end.
        normals: per contact, its inward unit normals (G) at the interval's start and end.
        item: the item's rotations (G) at the interval's start and end.
        dt: the interval [s].
    """
    turn = _vee(item[1] @ item[0].T) / dt
    drills = []
    for (start, end), (nu0, nu1) in zip(rods, normals, strict=True):
        nu = (nu0 + nu1) / ca.norm_2(nu0 + nu1)
        drills.append(ca.dot(_vee(end @ start.T) / dt - turn, nu))
    return 0.5 * (drills[0] - drills[1])


def _vee(m):
    """The axial vector of the skew part of a 3x3 matrix."""
    return 0.5 * ca.vertcat(m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1])


def aim_roll(robot: Robot, problem: RollProblem, angle: float) -> None:
    """Set the turn of a problem built with ``variable_angle`` to ``angle`` [rad], and its
    initial guess to the one :func:`build_roll` makes for that turn.

    Raises:
        InputError: the problem's turn is fixed (built without ``variable_angle``).
    """
    if problem.angle_parameter is None:
        raise InputError("this roll problem's turn is fixed; build it with variable_angle=True")
    opti = problem.opti
    opti.set_value(problem.angle_parameter, float(angle))
    layout = problem.variables
    knots = [layout.knot(k) for k in range(len(problem.times))]
    _initial_guess(
        robot, opti, problem.start, problem.surface, problem.axis, problem.times, angle, knots
    )
    layout.guess_controls()


def _initial_guess(robot, opti, start, surface, a, times, angle, knots):
    """The item turning in place, each contact swept about ``a`` by the rolling ratio of a
    sphere (the sock centre circles the item's centre while the item turns further)."""
    target = angle
    r_sock = robot.geometry.sock_radius
    ramp = min_jerk(times / times[-1])[0]  # the time law the turn follows
    for i in (0, 1):
        u0 = start["surface"][i]
        g_point = start["r_gi"] @ u0
        radius = np.linalg.norm(g_point)
        ratio = radius / (radius + r_sock)
        tips = []
        for k, w in enumerate(ramp):
            sweep = Rotation.from_rotvec(a * target * w * ratio)
            turn = Rotation.from_rotvec(a * target * w).as_matrix() @ start["r_gi"]
            point_g = start["centre"] + sweep.apply(g_point)
            in_item = turn.T @ (point_g - start["centre"])
            opti.set_initial(knots[k].coords[i], surface.coordinates(in_item))
            opti.set_initial(knots[k].force[i], sweep.apply(start["force"][i]))
            tips.append(point_g + sweep.apply(g_point / radius) * r_sock)
        try:
            joints = robot.sticks[i].ik(robot.tip_in_mount(i, np.array(tips)))
            guess = tree_coordinates(robot, i, joints)
        except LimitError:
            guess = np.tile(start["x"][i], (len(times), 1))
        for k in range(len(times)):
            opti.set_initial(knots[k].x[3 * i : 3 * i + 3], guess[k])
    for k in range(len(times)):
        opti.set_initial(knots[k].centre, start["centre"])


def check_roll_options(options: RollOptions) -> None:
    """Refuse options no roll can be built with.

    Raises:
        InputError: a friction margin below 1, a non-positive duration or knot spacing, or an
            unknown solver (naming the valid ones).
    """
    if options.friction_margin < 1.0 or options.duration <= 0 or options.dt <= 0:
        raise InputError(
            f"friction_margin must be >= 1, duration and dt positive; got "
            f"{options.friction_margin}, {options.duration} s and {options.dt} s"
        )
    if options.solver not in LAYOUTS:
        raise InputError(f"unknown roll solver {options.solver!r}; valid: {tuple(LAYOUTS)}")
    if not (np.isfinite(options.max_tip_speed) and options.max_tip_speed > 0):
        raise InputError(f"max_tip_speed must be positive, got {options.max_tip_speed!r} m/s")
    if not (np.isfinite(options.max_drill_rate) and options.max_drill_rate > 0):
        raise InputError(f"max_drill_rate must be positive, got {options.max_drill_rate!r} rad/s")
    if not (np.isfinite(options.max_turn_rate) and options.max_turn_rate > 0):
        raise InputError(f"max_turn_rate must be positive, got {options.max_turn_rate!r} rad/s")
    if not (np.isfinite(options.sensor_margin) and 0.0 <= options.sensor_margin < 1.0):
        raise InputError(
            f"sensor_margin must lie in [0, 1) (a share of the sensor limits), got "
            f"{options.sensor_margin!r}"
        )


def check_roll_request(angle: float, axis: str, options: RollOptions) -> None:
    """Refuse a non-finite or zero angle, and a put-down after a turn about y.

    Raises:
        InputError: the angle, or ``put_down`` about y (the contacts end at two heights, so
            no grasp along the line between them rests the item on the support).
    """
    if options.put_down and axis != "z":
        raise InputError(
            f"put_down needs a turn about z (the contacts stay level); got axis {axis!r}"
        )
    if not np.isfinite(angle) or abs(angle) < 1e-9:
        raise InputError(f"roll angle must be a finite non-zero angle, got {angle!r} rad")
    if abs(angle) > 2 * np.pi:
        raise PlanningError(
            f"a roll of {np.degrees(angle):.0f} deg is more than a full turn", limit="angle"
        )
