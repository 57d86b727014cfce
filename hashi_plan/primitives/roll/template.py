r"""The roll problem's rows, built once per structure and solved for any item and turn.

The rows are those of :mod:`hashi_plan.primitives.roll.problem` (its docstring states them).
Every number that differs between two strokes of the same structure enters as a parameter
(:func:`roll_parameters`): the turn, the held state the stroke starts from, the item's mass,
inertia, size, stiffness, friction and damage force, and the limits and weights; what fixes
the rows, and so the problem's sparsity, is a :class:`RollStructure`. A built
:class:`RollTemplate` keeps its solvers set up
(:class:`~hashi_plan.primitives.core.setup.SetUpNlp`), so a second stroke of the same structure
costs one solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.primitives.core.clearance import shaft_allowance
from hashi_plan.primitives.core.contact import PYRAMID_FACES
from hashi_plan.primitives.core.interrupt import interruptible
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.core.parameters import ParameterLayout
from hashi_plan.primitives.core.rows import Rows
from hashi_plan.primitives.core.setup import SetUpNlp
from hashi_plan.primitives.core.stick_model import stick_function
from hashi_plan.primitives.core.stick_rows import LoadLimits, contact_stick_rows
from hashi_plan.primitives.roll.layout import KnotView, RollVariables
from hashi_plan.primitives.roll.options import AXES, ROLL_WEIGHTS
from hashi_plan.primitives.roll.surface import RollingSurface
from hashi_plan.robot.geometry import in_hand_shaft_points, tip_bending_stiffness
from hashi_plan.robot.model import Robot


@dataclass(frozen=True)
class RollStructure:
    """What fixes a stroke's rows: two strokes of one structure share a built problem.

    Attributes:
        axis: the roll axis, ``"y"`` or ``"z"`` of the gripper frame.
        shape: the rolling surface's family: ``"ellipsoid"`` (spheres too), ``"cylinder"``
            or ``"capsule"``.
        item_axis: a cylinder's or capsule's own axis in the item frame (``"z"`` for round
            items).
        size: surface coordinates per contact.
        n_knots: knot count; dt: knot spacing [s].
        put_down: the last knot keeps inside the put-down grasp's cone and least squeeze.
        solver: ``"ipopt"`` or ``"fatrop"`` (the variables' layout).
    """

    axis: str
    shape: str
    item_axis: str
    size: int
    n_knots: int
    dt: float
    put_down: bool
    solver: str


def roll_parameters(size: int) -> ParameterLayout:
    """The parameter vector of a stroke whose contacts have ``size`` surface coordinates.

    Blocks: ``angle`` [rad]; the held state, in the gripper frame: ``item_rotation`` (3x3),
    ``joints`` (both sticks' tree coordinates), ``centre`` [m], ``coords`` (both contacts'),
    ``force`` [N], ``torsion`` (over the torsional friction length, [N]), ``gravity``
    [m/s^2]; the item: ``mass`` [kg], ``inertia`` (principal, [kg m^2]), ``stiffness``
    [N/m], ``damage_force`` [N], ``patch`` (torsional friction length [m]), ``mu`` (friction
    over the margin), ``friction_margin``, ``half_extents`` [m], ``side`` [m]; the limits:
    ``min_normal_force``, ``min_squeeze`` [N], ``max_tip_speed`` [m/s], ``max_drill_rate``
    [rad/s], ``sensor_force`` [N], ``sensor_torque`` [N m] (less the stroke's margin),
    ``horn_torque`` [N m], ``platform_force`` [N], ``platform_speed`` [m/s], ``horn_speed``
    [rad/s]; and one ``w_<name>`` per objective weight
    (:data:`~hashi_plan.primitives.roll.options.ROLL_WEIGHTS`).
    """
    return ParameterLayout(
        [
            ("angle", 1),
            ("item_rotation", 9),
            ("joints", 6),
            ("centre", 3),
            ("coords", 2 * size),
            ("force", 6),
            ("torsion", 2),
            ("gravity", 3),
            ("mass", 1),
            ("inertia", 3),
            ("stiffness", 1),
            ("damage_force", 1),
            ("patch", 1),
            ("mu", 1),
            ("friction_margin", 1),
            ("half_extents", 3),
            ("side", 1),
            ("min_normal_force", 1),
            ("min_squeeze", 1),
            ("max_tip_speed", 1),
            ("max_drill_rate", 1),
            ("sensor_force", 1),
            ("sensor_torque", 1),
            ("horn_torque", 1),
            ("platform_force", 1),
            ("platform_speed", 1),
            ("horn_speed", 1),
            *((f"w_{name}", 1) for name in ROLL_WEIGHTS),
        ]
    )


@dataclass(frozen=True)
class RollTemplate:
    """A built stroke: its ``Opti`` problem, parameters and solvers.

    Attributes:
        structure: what its rows are.
        opti: the problem (its parameters hold no values: solves take them from a
            :class:`~hashi_plan.primitives.roll.problem.RollProblem`).
        parameters: the parameter vector's layout; p: the vector (``opti.p``).
        variables: the unknowns' layout, and where each lies in ``opti.x``.
        wrench: per knot, each stick's predicted sensor wrench (force [N], torque [N m], in
            the sensor frame): the expressions the sensor limits bound.
        nlp: the solvers, each set up once.
    """

    structure: RollStructure
    opti: ca.Opti
    parameters: ParameterLayout
    p: ca.MX
    variables: RollVariables
    wrench: list
    nlp: SetUpNlp


def _rot(axis: np.ndarray, angle):
    """Rodrigues' rotation about a fixed unit ``axis`` by a symbolic ``angle``."""
    k = ca.DM(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]))
    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)


class _Stroke:
    """The shared pieces of a stroke's rows while :func:`build_roll_template` writes them."""

    def __init__(self, robot: Robot, structure: RollStructure, opti: ca.Opti, q: dict) -> None:
        self.robot, self.structure, self.q = robot, structure, q
        self.a = AXES[structure.axis]
        self.surface = RollingSurface(
            structure.shape, structure.item_axis, q["half_extents"], structure.size, q["side"]
        )
        self.fns = [stick_function(robot, 0), stick_function(robot, 1)]
        self.dt = structure.dt
        self.times = np.arange(structure.n_knots) * self.dt
        self.layout = RollVariables(
            opti, structure.n_knots, structure.size, self.dt, staged=structure.solver == "fatrop"
        )
        self.knots = [self.layout.knot(k) for k in range(structure.n_knots)]
        # the turn follows a minimum-jerk time law: smooth, at rest at both ends
        self.ramp = min_jerk(self.times / self.times[-1], self.times[-1])
        start = ca.reshape(q["item_rotation"], 3, 3)
        self.rotations = [_rot(self.a, q["angle"] * float(r)) @ start for r in self.ramp[0]]
        self.rates = [self.layout.stick_rates(k) for k in range(structure.n_knots)]
        # per knot and stick: (contact(), the stick model's named outputs)
        self.models = [
            [self._model(knot, k, i) for i in (0, 1)] for k, knot in enumerate(self.knots)
        ]

    def contact(self, knot: KnotView, k: int, i: int):
        """Contact ``i``'s surface point (item frame), inward normal, normal force, the
        dented point where the force acts, and the sock centre (of the bent rod), G."""
        u, n_out = self.surface.point(knot.coords[i])
        normal = -(self.rotations[k] @ n_out)
        fn = ca.dot(knot.force[i], normal)
        point = knot.centre + self.rotations[k] @ u
        dented = point + fn / self.q["stiffness"] * normal
        return u, normal, fn, point, dented, dented - self.robot.geometry.sock_radius * normal

    def _model(self, knot: KnotView, k: int, i: int):
        """Contact ``i``'s geometry at knot ``k`` (:meth:`contact`) and its stick's model."""
        geometry = self.contact(knot, k, i)
        tau = self.q["patch"] * knot.torsion[i]  # the sock's torsion loads the sensor too
        out = self.fns[i](
            x=knot.x[3 * i : 3 * i + 3],
            xdot=self.rates[k][3 * i : 3 * i + 3],
            f=knot.force[i],
            tau_n=tau,
            n=geometry[1],
            g_eff=self.q["gravity"],
        )
        return geometry, out

    def next_geometry(self, k: int, i: int):
        """Contact ``i``'s (surface point, normal, sock centre, sensor rotation) at knot
        ``k + 1``, as stage ``k``'s rows may use them."""
        if not self.layout.staged:
            (u, normal, _, _, _, centre), out = self.models[k + 1][i]
            return u, normal, centre, out["sensor_rotation"]
        knot = self.layout.next_knot(k)
        u, normal, _, _, _, centre = self.contact(knot, k + 1, i)
        zero = ca.DM.zeros(3)
        rod = self.fns[i](
            x=knot.x[3 * i : 3 * i + 3], xdot=zero, f=zero, tau_n=0, n=zero, g_eff=zero
        )
        return u, normal, centre, rod["sensor_rotation"]

    def start_rows(self, rows: Rows) -> None:
        """Start held as the grasp left it, at rest."""
        q, knot, z = self.q, self.knots[0], self.structure.size
        rows.equal(knot.x, q["joints"])
        rows.equal(knot.centre, q["centre"])
        for i in (0, 1):
            rows.equal(knot.coords[i], q["coords"][i * z : (i + 1) * z])
            rows.equal(knot.force[i], q["force"][3 * i : 3 * i + 3])
            rows.equal(knot.torsion[i], q["torsion"][i])
        rows.equal(self.layout.start_displacement())

    def speed_rows(self, rows: Rows, k: int, i: int) -> None:
        """Over the interval after knot ``k``: platform, horn and tip speeds."""
        q, out = self.q, self.models[k][i][1]
        rows.within(-q["platform_speed"], self.rates[k][3 * i], q["platform_speed"])
        rows.within(-q["horn_speed"], out["servo_rate"], q["horn_speed"])
        rows.at_most(ca.sumsqr(out["tip_velocity"]), q["max_tip_speed"] ** 2)

    def surface_rows(self, rows: Rows, k: int, i: int) -> None:
        """Contact ``i``'s surface coordinates at knot ``k`` on the surface (round items: not
        at knot 0, whose coordinates are fixed, so that the row would repeat them)."""
        s = self.knots[k].coords[i]
        if self.surface.size == 3:
            if k > 0:
                rows.equal(self.surface.equalities(s))
        else:
            bounded, lo, hi = self.surface.bounds(s)
            rows.within(lo[0], bounded, hi[0])

    def contact_rows(self, rows: Rows, k: int, i: int):
        """Knot ``k``'s rows of contact ``i`` and its stick (tip, hardware, friction, shaft
        clearance); returns the force, its moment about the centre, the tip, and the cost."""
        q, g, knot = self.q, self.robot.geometry, self.knots[k]
        f = knot.force[i]
        (_, normal, fn, point, dented, _), out = self.models[k][i]
        contact_stick_rows(
            rows,
            self.robot,
            i,
            out,
            travel=knot.x[3 * i],
            contact=(point, normal, fn, q["stiffness"]),
            limits=LoadLimits(
                q["sensor_force"], q["sensor_torque"], q["horn_torque"], q["platform_force"]
            ),
        )
        k_rod = tip_bending_stiffness(g)
        tangential = f - fn * normal
        rows.within(q["min_normal_force"], fn, q["damage_force"])
        handed = k == self.structure.n_knots - 1 and self.structure.put_down
        # a put-down grasp takes over the last knot: its polyhedral cone (the smooth cone of
        # mu cos(pi/8), inscribed in it) and its least squeeze
        cone = q["mu"] * np.cos(np.pi / PYRAMID_FACES) if handed else q["mu"]
        rows.at_most(ca.sumsqr(tangential) - (cone * fn) ** 2, 0.0)
        if handed:
            rows.at_least(fn, q["min_squeeze"])
        torsion = knot.torsion[i]
        rows.at_most(torsion - fn / q["friction_margin"], 0.0)
        rows.at_most(-torsion - fn / q["friction_margin"], 0.0)
        # the shaft above the sock stays clear of the item by its radius, less the grasp's
        # allowances for the item's dent and the rod's bending
        for dist, profile in in_hand_shaft_points(g):
            shaft = self.rotations[k].T @ (out["tip"] - dist * out["axis"] - knot.centre)
            allowance = shaft_allowance(fn, q["stiffness"], k_rod, profile)
            rows.at_least(self.surface.clearance(shaft, g.stick_radius - allowance), 0.0)
        moment = ca.cross(dented - knot.centre, f) + q["patch"] * torsion * normal
        cost = (
            q["w_squeeze"] * fn**2
            + q["w_tangential"] * ca.sumsqr(tangential)
            + q["w_torsion"] * torsion**2
        )
        return f, moment, out["tip"], cost

    def item_rows(self, rows: Rows, k: int, force, moment, tips) -> None:
        """Knot ``k``'s socks apart and the item's Newton-Euler equations."""
        q, a, r = self.q, self.a, self.rotations[k]
        rows.at_least(ca.sumsqr(tips[1] - tips[0]), (2 * self.robot.geometry.sock_radius) ** 2)
        _, ramp_rate, ramp_spin = self.ramp
        rate, spin = q["angle"] * float(ramp_rate[k]), q["angle"] * float(ramp_spin[k])
        inertia = r @ ca.diag(q["inertia"]) @ r.T
        euler = inertia @ (spin * a) + rate**2 * ca.cross(ca.DM(a), inertia @ a)
        rows.equal(force, q["mass"] * (self.layout.acceleration(k) - q["gravity"]))
        rows.equal(moment, euler)

    def spin_rows(self, rows: Rows, k: int, ends) -> None:
        """Over the interval after knot ``k``: the socks' common spin within its bound;
        ``ends`` each contact's :meth:`next_geometry`."""
        rods = [(self.models[k][i][1]["sensor_rotation"], ends[i][3]) for i in (0, 1)]
        normals = [(self.models[k][i][0][1], ends[i][1]) for i in (0, 1)]
        turn = (self.rotations[k], self.rotations[k + 1])
        common = common_spin(rods, normals, turn, self.dt)
        rows.within(-self.q["max_drill_rate"], common, self.q["max_drill_rate"])

    def rolling_rows(self, rows: Rows, k: int, ends) -> None:
        """Over the interval after knot ``k``: rolling without slip at each contact, in both
        tangent directions (midpoint rule); ``ends`` as :meth:`spin_rows` takes them."""
        g, a, knot = self.robot.geometry, self.a, self.knots[k]
        turn = (self.rotations[k], self.rotations[k + 1])
        centre_next = self.layout.next_knot(k).centre
        for i in (0, 1):
            (u0, nu0, _, _, _, o0), out = self.models[k][i]
            s0_rod = out["sensor_rotation"]
            u1, nu1, o1, s1_rod = ends[i]
            nu = 0.5 * (nu0 + nu1)
            v0 = s0_rod.T @ (g.sock_radius * nu0)  # contact from the sock centre, rod frame
            v1 = s1_rod.T @ (g.sock_radius * nu1)
            on_item = (centre_next - knot.centre) + (turn[1] - turn[0]) @ (0.5 * (u0 + u1))
            on_sock = (o1 - o0) + (s1_rod - s0_rod) @ (0.5 * (v0 + v1))
            t1 = ca.cross(ca.DM(a), nu)
            t1 = t1 / ca.norm_2(t1)
            t2 = ca.cross(nu, t1)
            slip = on_item - on_sock
            rows.equal(ca.dot(slip, t1))
            rows.equal(ca.dot(slip, t2))


@interruptible()  # Ctrl-C while CasADi builds stops as the build ends
def build_roll_template(robot: Robot, structure: RollStructure) -> RollTemplate:
    """Build a stroke's rows and objective for ``structure``, every number a parameter
    (:func:`roll_parameters`); nothing is solved.

    FATROP reads the rows stage by stage, so each is declared in its stage, the stage's gap
    row first (both layouts alike: IPOPT's iterations are the same or within the round-off
    scatter of a stroke near its reach: 106 against 112 for the cooked scallop's 90 degrees
    when its stroke reached 101); a stage's other rows are collected and declared together
    (:mod:`hashi_plan.primitives.core.rows`).
    """
    opti = ca.Opti()
    layout = roll_parameters(structure.size)
    p = opti.parameter(layout.size)
    q = layout.symbols(p)
    stroke = _Stroke(robot, structure, opti, q)
    n_knots, dt = structure.n_knots, structure.dt
    cost = 0
    rows = Rows()
    for k, knot in enumerate(stroke.knots):
        last = k == n_knots - 1
        stroke.layout.begin_stage(k)
        if k == 0:
            stroke.start_rows(rows)
        parts = []
        for i in (0, 1):
            stroke.surface_rows(rows, k, i)
            if not last:
                stroke.speed_rows(rows, k, i)
            if k > 0:  # knot 0 is the grasp's last, fixed whole: its rows hold already
                parts.append(stroke.contact_rows(rows, k, i))
                cost += dt * parts[-1][3]
        cost += dt * q["w_rate"] * ca.sumsqr(stroke.rates[k])
        if not last:
            ends = [stroke.next_geometry(k, i) for i in (0, 1)]  # at knot k + 1
            stroke.spin_rows(rows, k, ends)
        if k > 0:
            force, moment, tips, _ = (list(column) for column in zip(*parts, strict=True))
            stroke.item_rows(rows, k, force[0] + force[1], moment[0] + moment[1], tips)
            cost += dt * q["w_centre"] * ca.sumsqr(knot.centre - q["centre"])
        if not last:
            stroke.rolling_rows(rows, k, ends)
        if k == n_knots - 2:
            # at rest at the end: a row of the stage before the last, on the last knot as that
            # stage writes it (the last stage has no controls, and FATROP takes no more
            # equality rows in a stage than it has unknowns)
            rows.equal(stroke.layout.end_displacement())
        rows.declare(opti)  # before the next stage's gap row
    opti.minimize(cost)
    stroke.layout.locate()
    wrench = [tuple(out["wrench"] for _, out in model) for model in stroke.models]
    return RollTemplate(
        structure=structure,
        opti=opti,
        parameters=layout,
        p=p,
        variables=stroke.layout,
        wrench=wrench,
        nlp=SetUpNlp(opti),
    )


def common_spin(rods, normals, item, dt: float):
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
