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

import numpy as np

from hashi_plan.errors import LimitError
from hashi_plan.items import Item
from hashi_plan.primitives.core.stick_model import tree_coordinates
from hashi_plan.primitives.flip.template import (
    FLIP_WEIGHTS,
    FORCE,
    NX,
    SUPPORT,
    WHERE,
    FlipKnot,
    FlipStructure,
    FlipTemplate,
    build_flip_template,
)
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.robot.limits import sensor_bounds, usable_limits
from hashi_plan.robot.model import Robot

ENDS = ("place", "hold")
SOLVERS = ("ipopt", "fatrop")
#: How a flip is made (:mod:`hashi_plan.primitives.flip.solve` describes each): ``"line"`` turns the
#: item over about one grasp line, ``"regrasp"`` by two quarter turns with a regrasp while it
#: stands on its side, ``"auto"`` the first unless the item is too thin for it.
STRATEGIES = ("auto", "line", "regrasp")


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


@dataclass(frozen=True)
class FlipProblem:
    """One flip, built: the template of its structure and the numbers of this flip.

    Attributes:
        template: the built rows and solvers (shared by every flip of the structure).
        track: the item's prescribed motion; start: the state it starts from.
        points: the grasp's contact points on the item (item frame) [m].
        parameters: the parameter vector, the shared block then the knots' columns.
        x0: the initial guess, in ``template.opti.x``'s order.
    """

    template: FlipTemplate
    track: FlipTrack
    start: dict
    points: tuple[np.ndarray, np.ndarray]
    parameters: np.ndarray
    x0: np.ndarray


def build_flip(
    robot: Robot,
    item: Item,
    start: dict,
    track: FlipTrack,
    options: FlipOptions,
    elastic: bool = False,
    *,
    templates: dict | None = None,
) -> FlipProblem:
    """Build the flip NLP (see the module docstring); nothing is solved.

    Args:
        start: the state the flip starts from, gripper frame: socks touching with no force
            (:attr:`hashi_plan.primitives.flip.setup.FlipSetup.start`).
        track: the item's motion, whose first knot is ``start``.
        elastic: the diagnostic problem: each family of
            :data:`~hashi_plan.primitives.flip.template.SLACK_FAMILIES` may be exceeded by a
            slack (one per family, over the whole flip) at a cost of
            :data:`~hashi_plan.primitives.flip.template.ELASTIC_WEIGHT` per unit, so that it
            always solves and says which limit binds and by how much.
        templates: built templates by structure, to take this flip's from and keep it in (a
            planner's :func:`~hashi_plan.primitives.core.setup.built_problems`); ``None``
            builds one for this flip alone.
    """
    points = tuple(np.asarray(u, dtype=float) for u in start["surface"])
    normals = tuple(-item.normal_at(u) for u in points)  # inward, item frame
    structure = flip_structure(item, track, normals, elastic)
    template = None if templates is None else templates.get(structure)
    if template is None:
        template = build_flip_template(robot, structure)
        if templates is not None:
            templates[structure] = template
    shared = template.shared.pack(_shared_values(robot, item, start, points, normals, options))
    columns = [template.knot.pack(v) for v in _knot_values(track, normals)]
    x0 = np.zeros(template.nx)
    x0[template.states] = _initial_guess(robot, item, start, track, points, normals)
    for index in template.slack.values():
        x0[index] = 1.0
    return FlipProblem(
        template=template,
        track=track,
        start=start,
        points=points,
        parameters=np.concatenate([shared, np.concatenate(columns)]),
        x0=x0,
    )


def flip_structure(item: Item, track: FlipTrack, normals, elastic: bool) -> FlipStructure:
    """Which rows each knot of ``track`` has (``normals``: the contacts' inward normals, item
    frame): the support's while it carries the item, sliding torsion where the item spins
    relative to a sock, the release's and the let-go's."""
    knots = []
    n_knots = len(track.times)
    for k in range(n_knots):
        spin = [float(track.angular_velocity[k] @ (track.rotation[k] @ n)) for n in normals]
        knots.append(
            FlipKnot(
                supported=bool(np.all(np.isfinite(track.support[k]))),
                spinning=(abs(spin[0]) > 1e-12, abs(spin[1]) > 1e-12),
                releasing=track.released and track.phases[k] == "release",
                let_go=track.released and k == n_knots - 1,
            )
        )
    return FlipStructure(tuple(knots), item.shape, item.axis, elastic)


def _shared_values(robot: Robot, item: Item, start: dict, points, normals, options) -> dict:
    """The numbers every knot shares, by the names of
    :func:`~hashi_plan.primitives.flip.template.flip_parameters`."""
    usable = usable_limits(robot, options.grasp)
    force_bound, torque_bound = sensor_bounds(robot, options.grasp.sensor_limit)
    margin = options.grasp.friction_margin
    start_state = np.concatenate(
        [*start["x"], *start["force"], start["torsion"], start["support"], [0.5]]
    )
    floor = options.grasp.support_height + robot.geometry.sock_radius
    return {
        "mass": item.mass,
        "inertia": item.inertia,
        "stiffness": item.contact_stiffness,
        "damage_force": item.damage_force,
        "half_extents": item.half_extents,
        "mu": item.friction / margin,
        "mu_s": item.support_friction / margin,
        "mu_t": item.torsional_friction,
        "mu_t_static": item.torsional_friction / margin,
        "points": np.concatenate(points),
        "normals": np.concatenate(normals),
        "start": start_state,
        "min_normal_force": options.min_normal_force,
        "min_support_force": options.min_support_force,
        "tip_floor": floor + options.grasp.support_clearance,
        "sensor_force": force_bound,
        "sensor_torque": torque_bound,
        "horn_torque": usable["horn_torque"],
        "platform_force": usable["platform_force"],
        "platform_speed": usable["platform_speed"],
        "horn_speed": usable["horn_speed"],
        **{f"w_{name}": options.weights[name] for name in FLIP_WEIGHTS},
    }


def _knot_values(track: FlipTrack, normals) -> list[dict]:
    """Each knot's prescribed motion, by the names of
    :func:`~hashi_plan.primitives.flip.template.knot_parameters`."""
    n_knots = len(track.times)
    dts = np.diff(track.times)
    columns = []
    for k in range(n_knots):
        r_gi, ends = track.rotation[k], track.support[k]
        up = track.base_rotation[k].T @ np.array([0.0, 0.0, 1.0])
        inward = [r_gi @ n for n in normals]
        supported = np.all(np.isfinite(ends))
        columns.append(
            {
                "rotation": r_gi,
                "centre": track.centre[k],
                "omega": track.angular_velocity[k],
                "alpha": track.angular_acceleration[k],
                "acceleration": track.acceleration[k],
                "gravity": track.gravity[k],
                "up": up,
                "basis0": _tangent_basis(inward[0]),
                "basis1": _tangent_basis(inward[1]),
                "up_basis": _tangent_basis(up),
                "spin_sign": [np.sign(track.angular_velocity[k] @ n) for n in inward],
                "base_z": track.base_position[k][2],
                "base_row": track.base_rotation[k][2],
                "support_a": ends[0] if supported else np.zeros(3),
                "support_b": ends[1] if supported else np.zeros(3),
                "below": _below(ends, track.centre[k], up) if supported else 0.5,
                "dt": dts[min(k, n_knots - 2)],
            }
        )
    return columns


def _below(ends: np.ndarray, centre: np.ndarray, up: np.ndarray) -> float:
    """Where on the touching face ``ends`` the point below ``centre`` lies (0 at its first
    end, 1 at its second; 0.5 on a point contact)."""
    span = ends[1] - ends[0]
    flat = span - (span @ up) * up
    if np.linalg.norm(flat) < 1e-12:
        return 0.5
    return float(np.clip((centre - ends[0]) @ flat / (flat @ flat), 0.0, 1.0))


def _tangent_basis(normal: np.ndarray) -> np.ndarray:
    """Two unit tangents ``(3, 2)`` completing ``normal`` to a right-handed frame."""
    helper = np.array([0.0, 1.0, 0.0]) if abs(normal[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    t1 = np.cross(normal, helper)
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(normal, t1)])


def _initial_guess(robot, item, start, track, points, normals) -> np.ndarray:
    """The sticks on the prescribed contacts (closed-form IK), the start's forces, the weight
    on the support while it carries the item: each knot's state ``(K, NX)``."""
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
    return guess
