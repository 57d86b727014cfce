r"""The flip problem's rows, built once per structure and solved for any item and track.

The rows are those of :mod:`hashi_plan.primitives.flip.problem` (its docstring states them).
What fixes them is a :class:`FlipStructure`: the knot count and, per knot, which contact modes
hold (:class:`FlipKnot`), the item's shape (its signed distance), and whether the problem is
the elastic diagnosis. Every number enters as a parameter: the item, the grasp's contact
points, the start, the limits and weights (:func:`flip_parameters`), and each knot's
prescribed motion (a column of :func:`knot_parameters` per knot).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.primitives.core.clearance import item_gap, shaft_allowance
from hashi_plan.primitives.core.contact import friction_pyramid
from hashi_plan.primitives.core.interrupt import interruptible
from hashi_plan.primitives.core.parameters import ParameterLayout
from hashi_plan.primitives.core.rows import Rows
from hashi_plan.primitives.core.setup import SetUpNlp, locate
from hashi_plan.primitives.core.stick_model import stick_function
from hashi_plan.primitives.core.stick_rows import LoadLimits, contact_stick_rows
from hashi_plan.robot.geometry import in_hand_shaft_points, tip_bending_stiffness
from hashi_plan.robot.model import Robot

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
#: The objective's weights, as :class:`~hashi_plan.primitives.flip.problem.FlipOptions` names
#: them.
FLIP_WEIGHTS = ("squeeze", "tangential", "rate", "force_rate")


@dataclass(frozen=True)
class FlipKnot:
    """Which rows one knot has.

    Attributes:
        supported: the support carries the item (its cone, least force, contact point).
        spinning: per contact, the item spins relative to the sock (sliding torsion), else
            the static soft-finger cone.
        releasing: a placed item's squeeze is being released (normal force >= 0 only).
        let_go: the last knot of a place: no sock force, the support carries the weight.
    """

    supported: bool
    spinning: tuple[bool, bool]
    releasing: bool
    let_go: bool


@dataclass(frozen=True)
class FlipStructure:
    """What fixes a flip's rows: two flips of one structure share a built problem.

    Attributes:
        knots: each knot's rows.
        shape: the item's shape; item_axis: its own axis (for its signed distance).
        elastic: the diagnostic problem (:data:`SLACK_FAMILIES` relaxed at a cost).
    """

    knots: tuple[FlipKnot, ...]
    shape: str
    item_axis: str
    elastic: bool


def flip_parameters() -> ParameterLayout:
    """The flip's parameters shared by its knots: the item's ``mass`` [kg], principal
    ``inertia`` [kg m^2], contact ``stiffness`` [N/m], ``damage_force`` [N], ``half_extents``
    [m]; the friction coefficients over the margin ``mu`` (socks) and ``mu_s`` (support), the
    torsional friction length ``mu_t`` [m] and ``mu_t_static`` (over the margin); the grasp's
    contact ``points`` and inward ``normals`` (item frame, both contacts); the ``start`` state
    (:data:`NX`); the least ``min_normal_force`` and ``min_support_force`` [N]; the least world
    height of a tip, ``tip_floor`` [m]; the limits ``sensor_force`` [N], ``sensor_torque``,
    ``horn_torque`` [N m], ``platform_force`` [N], ``platform_speed`` [m/s], ``horn_speed``
    [rad/s]; and one ``w_<name>`` per objective weight (:data:`FLIP_WEIGHTS`)."""
    return ParameterLayout(
        [
            ("mass", 1),
            ("inertia", 3),
            ("stiffness", 1),
            ("damage_force", 1),
            ("half_extents", 3),
            ("mu", 1),
            ("mu_s", 1),
            ("mu_t", 1),
            ("mu_t_static", 1),
            ("points", 6),
            ("normals", 6),
            ("start", NX),
            ("min_normal_force", 1),
            ("min_support_force", 1),
            ("tip_floor", 1),
            ("sensor_force", 1),
            ("sensor_torque", 1),
            ("horn_torque", 1),
            ("platform_force", 1),
            ("platform_speed", 1),
            ("horn_speed", 1),
            *((f"w_{name}", 1) for name in FLIP_WEIGHTS),
        ]
    )


def knot_parameters() -> ParameterLayout:
    """One knot's column of the prescribed motion (gripper frame G unless named): the item's
    ``rotation`` (3x3, item to G), ``centre`` [m], ``omega`` [rad/s], ``alpha`` [rad/s^2] and
    ``acceleration`` [m/s^2]; the apparent ``gravity`` [m/s^2]; the world's ``up``; tangent
    bases (3x2) of each contact normal, ``basis0`` and ``basis1``, and of ``up``,
    ``up_basis``; each contact's ``spin_sign`` (the sign of the item's spin about its normal);
    the gripper's world height ``base_z`` [m] and the world z row of its rotation
    ``base_row``; the ends of the touching face, ``support_a`` and ``support_b`` [m]; where
    below the centre the support acts once let go, ``below``; and the interval after the knot,
    ``dt`` [s] (the last knot's: the one before)."""
    return ParameterLayout(
        [
            ("rotation", 9),
            ("centre", 3),
            ("omega", 3),
            ("alpha", 3),
            ("acceleration", 3),
            ("gravity", 3),
            ("up", 3),
            ("basis0", 6),
            ("basis1", 6),
            ("up_basis", 6),
            ("spin_sign", 2),
            ("base_z", 1),
            ("base_row", 3),
            ("support_a", 3),
            ("support_b", 3),
            ("below", 1),
            ("dt", 1),
        ]
    )


@dataclass(frozen=True)
class FlipTemplate:
    """A built flip: its ``Opti`` problem, parameters and solvers.

    Attributes:
        structure: what its rows are.
        opti: the problem; its parameters are the shared vector (:func:`flip_parameters`)
            then the knots' columns (:func:`knot_parameters`), column-major.
        shared, knot: the two parameter layouts.
        nx: the unknowns in ``opti.x`` (``Opti`` bakes the problem to count them: 30 ms).
        states: where each knot's state lies in ``opti.x``, ``(K, NX)``.
        slack: where each elastic slack lies in ``opti.x``, by family (elastic only).
        nlp: the solvers, each set up once.
    """

    structure: FlipStructure
    opti: ca.Opti
    shared: ParameterLayout
    knot: ParameterLayout
    nx: int
    states: np.ndarray
    slack: dict
    nlp: SetUpNlp


class _Flip:
    """The shared pieces of a flip's rows while :func:`build_flip_template` writes them."""

    def __init__(self, robot: Robot, structure: FlipStructure, q: dict, slack: dict) -> None:
        self.robot, self.structure, self.q = robot, structure, q
        self.fns = [stick_function(robot, 0), stick_function(robot, 1)]
        self.relax = {name: slack.get(name, 0) for name in SLACK_FAMILIES}
        self.elastic = structure.elastic
        self.shape = _Shaped(structure.shape, structure.item_axis, q["half_extents"])

    def contact_rows(self, rows: Rows, k: int, d: dict, state, rates):
        """Knot ``k``'s rows of both contacts and sticks (``d`` the knot's column by name);
        returns the cost and, after the first knot, the total force and moment on the item."""
        q, kind = self.q, self.structure.knots[k]
        r_gi, p = ca.reshape(d["rotation"], 3, 3), d["centre"]
        cost, total_force, total_moment = 0, 0, 0
        for i in (0, 1):
            f, tau = state[FORCE[i]], state[TORSION[i]]
            normal = r_gi @ q["normals"][3 * i : 3 * i + 3]
            point = p + r_gi @ q["points"][3 * i : 3 * i + 3]
            fn = ca.dot(f, normal)
            out = self.fns[i](
                x=state[3 * i : 3 * i + 3],
                xdot=rates[3 * i : 3 * i + 3],
                f=f,
                tau_n=tau,
                n=normal,
                g_eff=d["gravity"],
            )
            if k < len(self.structure.knots) - 1:
                rows.within(-q["platform_speed"], rates[3 * i], q["platform_speed"])
                rows.within(-q["horn_speed"], out["servo_rate"], q["horn_speed"])
            tangential = f - fn * normal
            cost += d["dt"] * (q["w_squeeze"] * fn**2 + q["w_tangential"] * ca.sumsqr(tangential))
            if k == 0:
                continue
            contact_stick_rows(
                rows,
                self.robot,
                i,
                out,
                travel=state[3 * i],
                contact=(point, normal, fn, q["stiffness"]),
                limits=LoadLimits(
                    q["sensor_force"], q["sensor_torque"], q["horn_torque"], q["platform_force"]
                ),
                # the flip's elastic problem relaxes the sensor torque alone
                relax={"sensor torque": self.relax["sensor torque"]} if self.elastic else None,
            )
            self._friction_rows(rows, kind, i, d, f, tau, fn)
            rows.at_least(d["base_z"] + ca.dot(d["base_row"], out["tip"]), q["tip_floor"])
            self._shaft_rows(rows, r_gi, p, out, fn)
            dented = point + fn / q["stiffness"] * normal
            total_force = total_force + f
            total_moment = total_moment + ca.cross(dented - p, f) + tau * normal
        return cost, total_force, total_moment

    def _friction_rows(self, rows: Rows, kind: FlipKnot, i: int, d: dict, f, tau, fn) -> None:
        """Contact ``i``'s squeeze, friction pyramid and torsion (sliding where the item
        spins relative to the sock, else the static cone); none at all once let go."""
        q, relax = self.q, self.relax
        if kind.let_go:
            # let go: no force and no moment (the cone rows would be 0 <= 0, degenerate)
            rows.equal(f)
            rows.equal(tau)
            return
        rows.at_least(fn, 0.0 if kind.releasing else q["min_normal_force"])
        rows.at_most(fn - relax["damage force"], q["damage_force"])
        grip = (q["mu"] + relax["sock friction"]) * fn
        basis = ca.reshape(d[f"basis{i}"], 3, 2)
        rows.at_most(PYRAMID @ (basis.T @ f) - grip, 0.0)
        if kind.spinning[i]:
            rows.equal(tau, -d["spin_sign"][i] * q["mu_t"] * fn)
        else:
            limit = q["mu_t_static"] * fn
            rows.at_most(tau - limit, 0.0)
            rows.at_least(tau + limit, 0.0)

    def _shaft_rows(self, rows: Rows, r_gi, p, out: dict, fn) -> None:
        """Each shaft point clear of the item by the shaft's radius, less the grasp's
        allowances for the item's dent and the rod's bending."""
        g = self.robot.geometry
        k_rod = tip_bending_stiffness(g)
        for dist, profile in in_hand_shaft_points(g):
            shaft = r_gi.T @ (out["tip"] - dist * out["axis"] - p)  # item frame
            allowance = shaft_allowance(fn, self.q["stiffness"], k_rod, profile)
            rows.at_least(item_gap(self.shape, shaft) + allowance, g.stick_radius)

    def item_rows(self, rows: Rows, k: int, d: dict, state, total_force, total_moment) -> None:
        """Knot ``k``'s support (its cone and least force while it carries the item, else
        none) and the item's Newton-Euler equations; once let go, the support carries the
        weight from below the centre."""
        q, kind, relax = self.q, self.structure.knots[k], self.relax
        support, lam = state[SUPPORT], state[WHERE]
        r_gi, p, up = ca.reshape(d["rotation"], 3, 3), d["centre"], d["up"]
        if kind.supported:
            a, b = d["support_a"], d["support_b"]
            rows.within(0.0, lam, 1.0)
            normal_force = ca.dot(support, up)
            rows.at_least(normal_force, q["min_support_force"])
            reach = (q["mu_s"] + relax["support friction"]) * normal_force
            basis = ca.reshape(d["up_basis"], 3, 2)
            rows.at_most(PYRAMID @ (basis.T @ support) - reach, 0.0)
            total_moment = total_moment + ca.cross(a + lam * (b - a) - p, support)
        else:
            rows.equal(support)
            rows.equal(lam, 0.5)
        total_force = total_force + support
        if kind.let_go:
            # Let go, at rest: the support carries the weight from below the centre. (Newton-
            # Euler would say so with moment rows that read 0 = 0, which FATROP, needing a
            # full-rank equality Jacobian, does not accept.)
            rows.equal(support, -q["mass"] * d["gravity"])
            rows.equal(lam, d["below"])
            return
        inertia = r_gi @ ca.diag(q["inertia"]) @ r_gi.T
        omega = d["omega"]
        euler = inertia @ d["alpha"] + ca.cross(omega, inertia @ omega)
        rows.equal(total_force, q["mass"] * (d["acceleration"] - d["gravity"]))
        rows.equal(total_moment, euler)


@dataclass(frozen=True)
class _Shaped:
    """The item's shape for :func:`~hashi_plan.primitives.core.clearance.item_gap`, its half
    extents parameters."""

    shape: str
    axis: str
    half_extents: object


@interruptible()  # Ctrl-C while CasADi builds stops as the build ends
def build_flip_template(robot: Robot, structure: FlipStructure) -> FlipTemplate:
    """Build a flip's rows and objective for ``structure``, every number a parameter; nothing
    is solved.

    Stage order, as FATROP's structure detection reads it: the state, the rates to the next
    state, the next state, the gap row, then the stage's own rows (states only in
    equalities). A stage's own rows are collected and declared together
    (:mod:`hashi_plan.primitives.core.rows`), before the next stage's gap row. The elastic
    slacks are global: that problem goes to IPOPT, whose layout does not matter.
    """
    opti = ca.Opti()
    shared, column = flip_parameters(), knot_parameters()
    n_knots = len(structure.knots)
    q = shared.symbols(opti.parameter(shared.size))
    data = opti.parameter(column.size, n_knots)
    slack = {name: opti.variable() for name in SLACK_FAMILIES} if structure.elastic else {}
    for value in slack.values():
        opti.subject_to(value >= 0)
    flip = _Flip(robot, structure, q, slack)
    states, controls = [], []
    x_next = opti.variable(NX)
    cost = 0
    rows = Rows()
    for k in range(n_knots):
        rows.declare(opti)  # stage k - 1's
        d = column.symbols(data[:, k])
        state = x_next
        states.append(state)
        if k < n_knots - 1:
            controls.append(opti.variable(NX))
            x_next = opti.variable(NX)
            opti.subject_to(x_next == state + d["dt"] * controls[-1])
            cost += q["w_force_rate"] * d["dt"] * ca.sumsqr(controls[-1][6:12])
        else:
            controls.append(ca.DM.zeros(NX))
        if k == 0:
            rows.equal(state, q["start"])
        rates = controls[-1][:6]
        cost += d["dt"] * q["w_rate"] * ca.sumsqr(rates)
        knot_cost, force, moment = flip.contact_rows(rows, k, d, state, rates)
        cost += knot_cost
        if k > 0:
            flip.item_rows(rows, k, d, state, force, moment)
    rows.declare(opti)  # the last stage's
    opti.minimize(cost + sum(ELASTIC_WEIGHT[name] * value for name, value in slack.items()))
    nx = opti.nx  # Opti bakes the problem to count it: 30 ms, so once
    state_index, slack_index = locate(opti, ca.horzcat(*states), ca.vertcat(*slack.values()), nx=nx)
    return FlipTemplate(
        structure=structure,
        opti=opti,
        shared=shared,
        knot=column,
        nx=nx,
        states=state_index.T,
        slack=dict(zip(slack, slack_index.ravel().tolist(), strict=True)),
        nlp=SetUpNlp(opti),
    )
