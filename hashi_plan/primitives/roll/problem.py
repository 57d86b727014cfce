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
  rod's turn over the interval, ``w`` the item's, as rates:
  :func:`~hashi_plan.primitives.roll.template.common_spin`);
- every limit of the grasp: sensor force and torque per axis (``sensor_margin`` inside), servo
  ranges, speeds and torques, platform travel, speed and force; the socks apart; the shafts
  (2 and 4 sock radii above the tip) clear of the item by their radius, less the dent and the
  rod's bending there (:meth:`~hashi_plan.primitives.roll.surface.RollingSurface.clearance`).

Objective: :math:`\sum_k \Delta t\,[w_n f_n^2 + w_t \lVert f_t\rVert^2 + w_\tau
(\tau/\mu_t)^2 + w_v \lVert\dot x\rVert^2 + w_c \lVert p - p_0\rVert^2]`: gentle, smooth,
and the item kept where it was held.

The rows are built once per :class:`~hashi_plan.primitives.roll.template.RollStructure`
(:mod:`hashi_plan.primitives.roll.template`) and every stroke's numbers enter as parameters:
:func:`build_roll` takes a kept template when one is given, packs the stroke's numbers and
makes its initial guess.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, LimitError
from hashi_plan.items import Item
from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.clearance import ROUND
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.core.scene import GRAVITY
from hashi_plan.primitives.core.stick_model import tree_coordinates
from hashi_plan.primitives.roll.options import (
    AXES,
    ROLL_WEIGHTS,
    RollOptions,
    check_roll_options,
    check_roll_request,
    largest_stroke,
)
from hashi_plan.primitives.roll.surface import RollingSurface, rolling_surface
from hashi_plan.primitives.roll.template import (
    RollStructure,
    RollTemplate,
    build_roll_template,
)
from hashi_plan.robot.limits import sensor_bounds, usable_limits
from hashi_plan.robot.model import Robot

__all__ = [
    "AXES",
    "RollOptions",
    "RollProblem",
    "build_roll",
    "check_roll_options",
    "check_roll_request",
    "held_state",
    "largest_stroke",
]


@dataclass(frozen=True)
class RollProblem:
    """One stroke, built: the template of its structure and the numbers of this stroke.

    Attributes:
        template: the built rows and solvers (shared by every stroke of the structure).
        item: the item rolled.
        start: the held state the stroke starts from (:func:`held_state`).
        surface: the item's rolling surface (numeric).
        angle: the turn [rad]; theta: the prescribed turn at each knot [rad].
        times: the knots' times from the stroke's start [s].
        axis: the roll axis, a unit vector of the gripper frame.
        parameters: the parameter vector
            (:func:`~hashi_plan.primitives.roll.template.roll_parameters`).
        x0: the initial guess, in ``template.opti.x``'s order.
    """

    template: RollTemplate
    item: Item
    start: dict
    surface: RollingSurface
    angle: float
    theta: np.ndarray
    times: np.ndarray
    axis: np.ndarray
    parameters: np.ndarray
    x0: np.ndarray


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


def build_roll(
    robot: Robot,
    item: Item,
    grasp: Plan,
    angle: float,
    axis: str,
    options: RollOptions | None = None,
    *,
    put_down: bool = False,
    templates: dict | None = None,
) -> RollProblem:
    r"""Build the roll NLP (see the module docstring); nothing is solved.

    Args:
        angle: the turn [rad].
        axis: ``"y"`` or ``"z"`` of the gripper frame.
        put_down: a grasp takes the last knot over to put the item down (a multi-stroke
            roll, :mod:`hashi_plan.primitives.roll.strokes`): there the force keeps inside that
            grasp's polyhedral cone (the smooth cone of :math:`\mu\cos(\pi/8)`, inscribed in it) and
            at least its ``min_squeeze``.
        templates: built templates by structure, to take this stroke's from and keep it in
            (a planner's :func:`~hashi_plan.primitives.core.setup.built_problems`); ``None``
            builds one for this stroke alone.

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
    n_knots = round(options.duration / options.dt) + 1
    dt = options.duration / (n_knots - 1)
    structure = RollStructure(
        axis=axis,
        shape="ellipsoid" if item.shape in ROUND else item.shape,
        item_axis="z" if item.shape in ROUND else item.axis,
        size=surface.size,
        n_knots=n_knots,
        dt=dt,
        put_down=put_down,
        solver=options.solver,
    )
    template = None if templates is None else templates.get(structure)
    if template is None:
        template = build_roll_template(robot, structure)
        if templates is not None:
            templates[structure] = template
    times = np.arange(n_knots) * dt
    values = _stroke_values(robot, item, start, surface, float(angle), options)
    guess = _initial_guess(robot, start, surface, a, times, float(angle))
    guess["torsion"] = np.tile(np.array(start["torsion"]) / item.torsional_friction, (n_knots, 1)).T
    return RollProblem(
        template=template,
        item=item,
        start=start,
        surface=surface,
        angle=float(angle),
        theta=float(angle) * min_jerk(times / times[-1])[0],
        times=times,
        axis=a,
        parameters=template.parameters.pack(values),
        x0=template.variables.initial(guess),
    )


def _stroke_values(
    robot: Robot, item: Item, start: dict, surface: RollingSurface, angle: float, options
) -> dict:
    """The numbers of one stroke, by the names of
    :func:`~hashi_plan.primitives.roll.template.roll_parameters`."""
    usable = usable_limits(robot, options.grasp)
    force_bound, torque_bound = sensor_bounds(robot, options.grasp.sensor_limit)
    keep = 1.0 - options.sensor_margin  # a stroke keeps this share of the sensor limits
    patch = item.torsional_friction  # the torsions are tau / mu_t [N]
    return {
        "angle": angle,
        "item_rotation": start["r_gi"],
        "joints": np.concatenate(start["x"]),
        "centre": start["centre"],
        "coords": np.concatenate([surface.coordinates(u) for u in start["surface"]]),
        "force": np.concatenate(start["force"]),
        "torsion": np.array(start["torsion"]) / patch,
        "gravity": start["gravity"],
        "mass": item.mass,
        "inertia": item.inertia,
        "stiffness": item.contact_stiffness,
        "damage_force": item.damage_force,
        "patch": patch,
        "mu": item.friction / options.friction_margin,
        "friction_margin": options.friction_margin,
        "half_extents": surface.half_extents,
        "side": surface.side,
        "min_normal_force": options.min_normal_force,
        "min_squeeze": options.grasp.min_squeeze,
        "max_tip_speed": options.max_tip_speed,
        "max_drill_rate": options.max_drill_rate,
        "sensor_force": keep * force_bound,
        "sensor_torque": keep * torque_bound,
        "horn_torque": usable["horn_torque"],
        "platform_force": usable["platform_force"],
        "platform_speed": usable["platform_speed"],
        "horn_speed": usable["horn_speed"],
        **{f"w_{name}": options.weights[name] for name in ROLL_WEIGHTS},
    }


def _initial_guess(
    robot: Robot, start: dict, surface: RollingSurface, a: np.ndarray, times, angle: float
) -> dict:
    """The item turning in place, each contact swept about ``a`` by the rolling ratio of a
    sphere (the sock centre circles the item's centre while the item turns further): per knot
    the stick states ``x`` (K, 6) and ``centre`` (K, 3), and per contact its ``coords``
    (2, K, size) and ``force`` (2, K, 3)."""
    r_sock = robot.geometry.sock_radius
    ramp = min_jerk(times / times[-1])[0]  # the time law the turn follows
    n = len(times)
    guess = {
        "x": np.zeros((n, 6)),
        "centre": np.tile(start["centre"], (n, 1)),
        "coords": np.zeros((2, n, surface.size)),
        "force": np.zeros((2, n, 3)),
    }
    for i in (0, 1):
        g_point = start["r_gi"] @ start["surface"][i]
        radius = np.linalg.norm(g_point)
        ratio = radius / (radius + r_sock)
        sweep = Rotation.from_rotvec(np.outer(angle * ramp * ratio, a))
        turn = Rotation.from_rotvec(np.outer(angle * ramp, a)).as_matrix() @ start["r_gi"]
        point_g = start["centre"] + sweep.apply(g_point)
        in_item = np.einsum("kji,kj->ki", turn, point_g - start["centre"])  # turn^T (p - c)
        guess["coords"][i] = [surface.coordinates(u) for u in in_item]
        guess["force"][i] = sweep.apply(start["force"][i])
        tips = point_g + sweep.apply(g_point / radius) * r_sock
        try:
            joints = robot.sticks[i].ik(robot.tip_in_mount(i, tips))
            guess["x"][:, 3 * i : 3 * i + 3] = tree_coordinates(robot, i, joints)
        except LimitError:
            guess["x"][:, 3 * i : 3 * i + 3] = start["x"][i]
    return guess
