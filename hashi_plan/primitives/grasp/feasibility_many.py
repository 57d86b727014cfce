"""The grasp feasibility query over many poses at once: one item, one protocol, N item yaws
and grasp lines, answered as arrays.

It asks, row by row, what :func:`~hashi_plan.primitives.grasp.feasibility.grasp_feasibility`
asks of one candidate, in the same order, and names the same limit
(``tests/test_feasibility_many.py`` holds the two equal on a seeded sweep):

1. the grasp line misses the item (the same for every yaw: refused all at once);
2. a squeeze along the line leaves a friction cone (the angles of each contact's normal),
   or no forces in the cones hold the item still (for the rows whose normals tilt off the
   horizontal, the item grasped above its equator,
   :func:`~hashi_plan.primitives.grasp.hold.holds_still_many`);
3. a tip cannot reach its open, approach or touching point (the closed-form IK's verdict per
   row, :meth:`~hashi_plan.kinematics.stick.StickKinematics.ik_verdicts`);
4. the squeeze friction needs exceeds what the damage force or the sensors allow (the load
   at each lifted knot is the same for every row: the item's centre of mass sits at the same
   place in the gripper whatever its yaw; the sensors' wrench per newton of squeeze is the
   stick model's, evaluated over all rows at once, ``wrench_function(...).map(N)``);
5. a shaft would cut the item at the touch.

What is the same for every row (the scene's heights, the knots' loads) is computed once from
the first candidate's scene; what changes with the yaws, as arrays ``(N, ...)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.core.scene import GRAVITY, GRIPPER_DOWN, Scene, default_item_yaw
from hashi_plan.primitives.core.stick_model import tree_coordinates, wrench_function
from hashi_plan.primitives.core.surface import normals, supports, surface_exits
from hashi_plan.primitives.grasp.budget import extreme_points, lifted_loads, programme_needs
from hashi_plan.primitives.grasp.feasibility import KINEMATIC_LIMITS, Feasibility
from hashi_plan.primitives.grasp.hold import (
    holds_still,
    holds_still_many,
    least_symmetric_normals,
    resting_load,
)
from hashi_plan.primitives.grasp.knot import SHAFT_POINTS
from hashi_plan.primitives.grasp.options import GraspOptions, check_grasp_options
from hashi_plan.primitives.grasp.problem import build_scene, grasp_centre_in_gripper
from hashi_plan.robot.limits import sensor_limits
from hashi_plan.robot.model import Robot

FloatArray = NDArray[np.float64]
#: The limits a refusal can name, in the order the sensors' allowances are compared (a tie
#: names the first, as :attr:`~hashi_plan.primitives.grasp.budget.SqueezeBudget.binding`).
FORCE_LIMITS = ("damage force", "sensor force", "sensor torque")


@dataclass(frozen=True)
class FeasibilityBatch:
    """The verdicts on N grasp candidates, as arrays.

    Attributes:
        item_yaws, grasp_yaws: the candidates [rad], ``(N,)``.
        feasible: ``(N,)`` bool.
        limit: ``(N,)`` the binding limit's name where refused (the names of
            :class:`~hashi_plan.primitives.grasp.feasibility.Feasibility`), else ``None``.
        least_squeeze: ``(N,)`` the larger normal force the grasp needs [N] (NaN where
            refused before the forces).
        allowed_squeeze: ``(N,)`` what the tightest force limit allows [N] (NaN likewise).
    """

    item_yaws: FloatArray
    grasp_yaws: FloatArray
    feasible: NDArray[np.bool_]
    limit: NDArray[np.object_]
    least_squeeze: FloatArray
    allowed_squeeze: FloatArray

    def __len__(self) -> int:
        return len(self.feasible)

    def verdict(self, i: int) -> Feasibility:
        """Row ``i`` as a :class:`~hashi_plan.primitives.grasp.feasibility.Feasibility`
        (its reason a short line naming the limit and the figures)."""
        need, allow = float(self.least_squeeze[i]), float(self.allowed_squeeze[i])
        if self.feasible[i]:
            reason = f"{need:.3g} N of {allow:.3g} N allowed"
        elif np.isfinite(need):
            reason = f"needs {need:.3g} N squeeze; the {self.limit[i]} limit allows {allow:.3g} N"
        else:
            reason = f"refused by the {self.limit[i]} limit"
        return Feasibility(bool(self.feasible[i]), self.limit[i], need, allow, reason)


def grasp_feasibility_many(
    robot: Robot,
    item: Item,
    options: GraspOptions | None = None,
    *,
    item_yaws: ArrayLike | None = None,
    grasp_yaws: ArrayLike | None = None,
) -> FeasibilityBatch:
    """The feasibility of pinching ``item`` with ``options`` at each pair of item yaw and
    grasp-line yaw [rad] (broadcast together; ``None``: the options' own, the item yaw's
    being the item's default where the options leave it unset).

    Raises:
        InputError: invalid options, or yaws that are not finite numbers.
    """
    options = options or GraspOptions()
    check_grasp_options(options)
    if (
        options.container is not None
        or options.rack is not None
        or options.wrist_tilt != 0.0
        or options.line_height is not None
        or options.strategy not in ("pinch", "auto")
    ):
        # its closed forms place the contacts of a level gripper over an open support, on a
        # line through the item's centre
        raise InputError(
            "feasible_many answers for the open-air pinch: options with a container, a rack, "
            "a wrist tilt, a grasp line's height or another strategy go to Planner.feasible "
            "or Planner.grasp"
        )
    if item_yaws is None:
        item_yaws = default_item_yaw(item) if options.item_yaw is None else options.item_yaw
    yaws, lines = _candidates(item_yaws, options.grasp_yaw if grasp_yaws is None else grasp_yaws)
    n = len(yaws)
    limit = np.full(n, None, dtype=object)
    need, allow = np.full(n, np.nan), np.full(n, np.nan)
    try:
        scene = build_scene(
            robot, item, dataclasses.replace(options, item_yaw=yaws[0], grasp_yaw=lines[0])
        )
    except PlanningError as err:  # the grasp line's height: the same for every yaw
        limit[:] = err.limit or "grasp line"
        return FeasibilityBatch(yaws, lines, np.zeros(n, bool), limit, need, allow)
    contacts = _contacts(robot, item, options, scene, yaws, lines)
    open_ = limit == None  # noqa: E711 (an object array, compared element-wise)
    outside, level = _outside_cones(item, options, contacts)
    limit[open_ & outside] = "friction cone"
    tilted = np.flatnonzero((limit == None) & ~level)  # noqa: E711
    limit[tilted[~_hold(scene, options, contacts, tilted)]] = "friction cone"
    joints = _reach(robot, contacts, limit)
    open_ = limit == None  # noqa: E711
    rows = np.flatnonzero(open_)
    if rows.size:
        need[rows], allow[rows], binding = _budget(robot, scene, options, contacts, joints, rows)
        over = need[rows] > allow[rows]
        limit[rows[over]] = binding[over]
        rows = rows[~over]
    if rows.size:
        limit[rows[_shafts_cut(robot, scene, contacts, joints, rows)]] = "shaft clearance"
    return FeasibilityBatch(yaws, lines, limit == None, limit, need, allow)  # noqa: E711


def _candidates(yaws, grasp_yaws) -> tuple[FloatArray, FloatArray]:
    try:
        yaws, lines = (
            np.asarray(a, dtype=float).ravel()
            for a in np.broadcast_arrays(
                np.asarray(yaws, dtype=float), np.asarray(grasp_yaws, dtype=float)
            )
        )
    except (TypeError, ValueError) as err:
        raise InputError(f"item_yaws and grasp_yaws must be numbers that broadcast: {err}") from err
    if not (np.all(np.isfinite(yaws)) and np.all(np.isfinite(lines))) or len(yaws) == 0:
        raise InputError("item_yaws and grasp_yaws must be finite, and at least one")
    return yaws.copy(), lines.copy()


@dataclass(frozen=True)
class _Contacts:
    """Both contacts of every row, gripper frame: ``(2, N, 3)`` arrays by stick, and each
    row's item-to-gripper rotation ``(N, 3, 3)``."""

    point: FloatArray
    normal: FloatArray
    touch: FloatArray
    pre: FloatArray
    open: FloatArray
    item_in_gripper: FloatArray


def _contacts(
    robot: Robot, item: Item, options: GraspOptions, scene: Scene, yaws, lines
) -> _Contacts:
    """Where each row's grasp line leaves the item (as
    :func:`~hashi_plan.primitives.core.scene.make_scene` places one)."""
    c, s = np.cos(yaws), np.sin(yaws)
    zero, one = np.zeros_like(c), np.ones_like(c)
    rot_item = np.stack([c, -s, zero, s, c, zero, zero, zero, one], axis=1).reshape(-1, 3, 3)
    r_gi = GRIPPER_DOWN.T @ rot_item
    com_g = scene.com_in_gripper
    # the grasp centre in the item frame: straight above (or at) the centre of mass, every yaw
    centre_item = scene.item_rotation_in_gripper.T @ (grasp_centre_in_gripper(robot) - com_g)
    line = np.stack([np.cos(lines), np.sin(lines), np.zeros_like(lines)], axis=1)
    sock = robot.geometry.sock_radius
    out = {"point": [], "normal": [], "touch": [], "pre": [], "open": []}
    for side in (-1.0, 1.0):
        direction = np.einsum("nji,nj->ni", rot_item, side * line)
        surface = surface_exits(item, direction, centre_item)
        point = np.einsum("nij,nj->ni", r_gi, surface) + com_g
        normal = -np.einsum("nij,nj->ni", r_gi, normals(item, surface))
        touch = point - sock * normal
        out["point"].append(point)
        out["normal"].append(normal)
        out["touch"].append(touch)
        out["pre"].append(touch - options.pre_gap * normal)
        out["open"].append(touch - options.open_distance * normal)
    return _Contacts(**{k: np.stack(v) for k, v in out.items()}, item_in_gripper=r_gi)


def _outside_cones(item: Item, options: GraspOptions, c: _Contacts):
    """Rows whose squeeze along the line leaves a cone, where both normals are horizontal
    (:func:`~hashi_plan.primitives.grasp.budget.check_line_in_cones`); and the rows whose
    normals are."""
    p0, p1 = c.point
    line = (p1 - p0) / np.linalg.norm(p1 - p0, axis=1, keepdims=True)
    angles = [
        np.arccos(np.clip(np.sum(normal * push, axis=1), -1.0, 1.0))
        for normal, push in zip(c.normal, (line, -line), strict=True)
    ]
    down = GRIPPER_DOWN.T @ GRAVITY / np.linalg.norm(GRAVITY)
    level = np.all(np.abs(c.normal @ down) < 1e-9, axis=0)
    cone = np.arctan(item.friction / options.friction_margin)
    return level & (np.maximum(*angles) >= cone), level


def _hold(scene: Scene, options: GraspOptions, c: _Contacts, rows) -> NDArray[np.bool_]:
    """Which of ``rows`` friction can hold still (:mod:`~hashi_plan.primitives.grasp.hold`):
    every row in closed form where the grasp has its half-turn symmetry, else one linear
    program per row."""
    margin = options.friction_margin
    mu, mu_t = scene.item.friction / margin, scene.item.torsional_friction / margin
    load, com = resting_load(scene), scene.com_in_gripper
    if rows.size == 0:
        return np.zeros(0, dtype=bool)
    try:
        return holds_still_many(c.point[:, rows], c.normal[:, rows], com, load, mu, mu_t)
    except ValueError:
        return np.array(
            [holds_still(c.point[:, r], c.normal[:, r], com, load, mu, mu_t) for r in rows],
            dtype=bool,
        )


def _reach(robot: Robot, c: _Contacts, limit: NDArray[np.object_]) -> FloatArray:
    """Name each open row's first unreachable point (stick 0's open, approach and touching
    points, then stick 1's); the touching joints of every row ``(2, N, 3)``."""
    touching = []
    for stick in (0, 1):
        for points in (c.open, c.pre, c.touch):
            tips = robot.tip_in_mount(stick, points[stick])
            joints, failed = robot.sticks[stick].ik_verdicts(tips)
            for kind, name in KINEMATIC_LIMITS:
                hit = np.array([f is not None and issubclass(f, kind) for f in failed])
                limit[hit & (limit == None)] = name  # noqa: E711
            other = np.array([f is not None for f in failed])
            limit[other & (limit == None)] = "joint range"  # noqa: E711
        touching.append(joints)
    return np.stack(touching)


def _budget(robot, scene: Scene, options: GraspOptions, c: _Contacts, joints, rows):
    """The squeeze each of ``rows`` needs, what its tightest force limit allows [N], and that
    limit's name (:func:`~hashi_plan.primitives.grasp.budget.squeeze_budget`, every row)."""
    item = scene.item
    mu = item.friction / options.friction_margin
    # the same at every yaw: the centre of mass does not move in the gripper
    times, loads = lifted_loads(scene)
    axis = c.normal[1][rows]
    along = axis @ loads.T  # (M, K)
    across = np.linalg.norm(loads[None] - along[..., None] * axis[:, None, :], axis=2)
    # as squeeze_budget: friction across the line, and the smaller normal's least squeeze
    bound = np.maximum(0.5 * (across / mu + np.abs(along)), np.abs(along) + options.min_squeeze)
    needed = np.maximum(np.max(bound, axis=1, initial=0.0), 0.0)
    tilted = np.linalg.norm(c.normal[0][rows] + c.normal[1][rows], axis=1) > 1e-9
    if np.any(tilted):
        needed[tilted] = _tilted_needs(times, loads, c, rows[tilted], mu, options.min_squeeze)
    sensor_force, sensor_torque = sensor_limits(robot, options.sensor_limit)
    allowed = np.full((3, len(rows)), np.inf)
    allowed[0] = item.damage_force
    g_eff = np.tile(scene.base(0.0).rotation.T @ GRAVITY, (len(rows), 1)).T
    for stick in (0, 1):
        x = tree_coordinates(robot, stick, joints[stick][rows]).T
        normal = c.normal[stick][rows].T
        wrench = wrench_function(robot, stick).map(len(rows))
        w0 = np.asarray(wrench(x, np.zeros_like(normal), normal, g_eff))
        w1 = np.asarray(wrench(x, normal, normal, g_eff)) - w0
        for i, (part, bound) in enumerate(
            ((slice(0, 3), sensor_force), (slice(3, 6), sensor_torque))
        ):
            per_newton, room = np.abs(w1[part]), bound - np.abs(w0[part])
            with np.errstate(divide="ignore", invalid="ignore"):
                value = np.min(np.where(per_newton > 0, room / per_newton, np.inf), axis=0)
            allowed[i + 1] = np.minimum(allowed[i + 1], value)
    binding = np.array(FORCE_LIMITS, dtype=object)[np.argmin(allowed, axis=0)]
    return np.maximum(needed, options.min_squeeze), np.min(allowed, axis=0), binding


def _tilted_needs(times, loads, c: _Contacts, rows, mu: float, least: float) -> FloatArray:
    """The squeeze ``rows`` whose normals are not opposite need (a line off a round item's
    centre; :func:`~hashi_plan.primitives.grasp.budget.programme_needs`): in closed form
    where the loads are vertical and the contacts half-turn symmetric (a lift of every
    shipped shape), else one programme per row."""
    n0, n1 = c.normal[0][rows], c.normal[1][rows]
    extreme = loads[extreme_points(loads)]
    vertical = np.all(np.abs(extreme[:, :2]).sum(axis=1) <= 1e-12 * np.abs(extreme[:, 2]))
    if vertical and np.allclose(n1, [-1.0, -1.0, 1.0] * n0, rtol=0.0, atol=1e-12):
        return np.max([least_symmetric_normals(n0, load, mu, least) for load in extreme], axis=0)
    pairs = zip(n0, n1, strict=True)
    return np.array([programme_needs(times, loads, np.stack(p), mu, least)[0] for p in pairs])


def _shafts_cut(robot: Robot, scene: Scene, c: _Contacts, joints, rows) -> NDArray[np.bool_]:
    """Which of ``rows`` have a shaft inside the item at the touch
    (:func:`~hashi_plan.primitives.grasp.shafts.shaft_margin`, every row)."""
    p0, p1 = c.point[0][rows], c.point[1][rows]
    line = p1 - p0
    line[:, 2] = 0.0
    line /= np.linalg.norm(line, axis=1, keepdims=True)
    r_ig = np.transpose(c.item_in_gripper[rows], (0, 2, 1))
    item, com_g = scene.item, scene.com_in_gripper
    reach_of = (
        supports(item, np.einsum("nij,nj->ni", r_ig, -line)),
        supports(item, np.einsum("nij,nj->ni", r_ig, line)),
    )
    sock, radius = robot.geometry.sock_radius, robot.geometry.stick_radius
    top = 0.5 * item.dimensions[2] - (com_g[2] - p0[:, 2])
    heights = sock + np.linspace(0.0, 1.0, SHAFT_POINTS)[None, :] * top[:, None]  # (M, S)
    cut = np.zeros(len(rows), dtype=bool)
    for stick, side in ((0, -1.0), (1, 1.0)):
        touch = c.touch[stick][rows]
        travel = np.zeros_like(touch)
        travel[:, 2] = joints[stick][rows, 0]
        axis = touch - robot.tip_in_gripper(stick, travel)
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        shaft = touch[:, None, :] - heights[..., None] * axis[:, None, :] - com_g
        reach = side * np.einsum("nsk,nk->ns", shaft, line)
        cut |= np.any(reach_of[stick][:, None] + radius - reach > 0.0, axis=1)
    return cut
