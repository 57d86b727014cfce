"""The grasp's closed-form necessary conditions: a squeeze along the grasp line inside the
friction cones, and the squeeze friction needs against the squeeze the limits allow.

``plan_grasp`` refuses by them before it builds anything, and the feasibility query
(:mod:`hashi_plan.primitives.grasp.feasibility`) answers by them without a solve: one set of
formulas for both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from hashi_plan.errors import PlanningError
from hashi_plan.primitives.core.scene import GRAVITY, Scene
from hashi_plan.primitives.core.stick_model import (
    shaft_stick_function,
    stick_function,
    tree_coordinates,
)
from hashi_plan.primitives.grasp.hold import holds_still, least_normal_forces, resting_load
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.robot.limits import sensor_limits
from hashi_plan.robot.model import Robot


def line_tilts(scene: Scene) -> tuple[list[float], tuple[float, float], bool]:
    """Each contact's angle between its normal and the push along the grasp line [rad], its
    share of the weight by the lever rule [N], and whether both normals are horizontal."""
    p0, p1 = (c.point for c in scene.contacts)
    span = float(np.linalg.norm(p1 - p0))
    line = (p1 - p0) / span
    along = float((scene.com_in_gripper - p0) @ line)
    weight = scene.item.mass * float(np.linalg.norm(GRAVITY))
    angles = [
        float(np.arccos(np.clip(contact.normal @ push, -1.0, 1.0)))
        for contact, push in zip(scene.contacts, (line, -line), strict=True)
    ]
    down = scene.base(0.0).rotation.T @ GRAVITY / np.linalg.norm(GRAVITY)  # gripper frame
    level = all(abs(contact.normal @ down) < 1e-9 for contact in scene.contacts)
    return angles, (weight * (span - along) / span, weight * along / span), level


def check_line_in_cones(scene: Scene, options: GraspOptions) -> None:
    """Refuse in closed form a grasp line that leaves a contact's friction cone.

    Once lifted, the base moves straight up, so the horizontal forces on the item cancel; with
    both normals horizontal (an upright item, a horizontal line) the socks' torsion has no
    vertical moment, so those forces lie along the line through the contacts. A squeeze along
    it meets contact ``i``'s normal at ``alpha_i`` and its tangential part is at least
    ``a sin alpha_i``, within the smooth cone ``(mu / s) a cos alpha_i`` (which holds the
    planner's pyramid) only if ``tan alpha_i < mu / s``.

    Raises:
        PlanningError: ``limit="friction cone"``, ``needed`` the larger angle [rad],
            ``allowed`` the cone's half angle [rad].
    """
    angles, _, level = line_tilts(scene)
    cone = float(np.arctan(scene.item.friction / options.friction_margin))
    stick = int(np.argmax(angles))
    if level and angles[stick] >= cone:
        raise PlanningError(
            f"no grasp of {scene.item.name} on this line: it meets the surface "
            f"{np.degrees(angles[stick]):.1f} deg off the normal at stick {stick}'s contact, "
            f"outside the friction cone ({np.degrees(cone):.1f} deg: friction "
            f"{scene.item.friction:g} with margin {options.friction_margin:g}), so a squeeze "
            "along it slips",
            limit="friction cone",
            needed=angles[stick],
            allowed=cone,
        )


def check_holds_still(scene: Scene, options: GraspOptions) -> None:
    """Refuse a tilted line on which no forces in the friction cones hold the item at rest.

    Where a contact's normal is not horizontal (a tilted wrist, a cradle) the closed form of
    :func:`check_line_in_cones` does not apply; the grasp's last knot, at rest in the lifted
    gripper, asks :func:`~hashi_plan.primitives.grasp.hold.holds_still` of its forces against
    the weight, with the margin, so a line that fails it cannot be planned.

    Raises:
        PlanningError: ``limit="friction cone"``.
    """
    if line_tilts(scene)[2]:
        return
    margin = options.friction_margin
    points = np.array([c.point for c in scene.contacts])
    normals = np.array([c.normal for c in scene.contacts])
    if not holds_still(
        points,
        normals,
        scene.com_in_gripper,
        resting_load(scene),
        scene.item.friction / margin,
        scene.item.torsional_friction / margin,
    ):
        raise PlanningError(
            f"no forces in the friction cones hold the {scene.item.name} still on this line "
            f"(its normals tilted off the horizontal; friction {scene.item.friction:g} with "
            f"margin {margin:g})",
            limit="friction cone",
        )


@dataclass(frozen=True)
class SqueezeBudget:
    """The squeeze a grasp needs at a contact, and what each limit allows [N].

    Attributes:
        needed: the least larger normal force friction needs, over the lifted knots [N].
        when: the time it is needed at [s].
        stick_needed: each contact's least normal force over the lifted knots [N] (the
            larger of the two is ``needed``; they differ where the load has a part along the
            line: the lower contact of a vertical line carries the weight).
        stick_allowed: what each limit allows at each contact, by the limit's name
            (``"damage force"``, ``"sensor force"``, ``"sensor torque"``) [N] (a shaft
            contact's lever on its sensor is shorter than a sock's).
    """

    needed: float
    when: float
    stick_needed: tuple[float, float]
    stick_allowed: tuple[dict[str, float], dict[str, float]]

    @property
    def allowed(self) -> dict[str, float]:
        """The squeeze each limit allows at both contacts [N], by the limit's name."""
        first, second = self.stick_allowed
        return {name: min(first[name], second[name]) for name in first}

    @property
    def binding(self) -> tuple[str, float]:
        """The tightest limit at either contact and the squeeze it allows [N]."""
        return min(self.allowed.items(), key=lambda kv: kv[1])

    @property
    def shortfall(self) -> tuple[int, str, float, float]:
        """The contact that comes nearest its limit (or past it): ``(stick, limit, needed,
        allowed)`` [N], by the ratio of the force it needs to the least its limits allow."""

        def ratio(stick: int) -> float:
            return self.stick_needed[stick] / min(self.stick_allowed[stick].values())

        stick = max((0, 1), key=ratio)
        limit, allowed = min(self.stick_allowed[stick].items(), key=lambda kv: kv[1])
        return stick, limit, self.stick_needed[stick], allowed


def squeeze_budget(robot: Robot, scene: Scene, options: GraspOptions) -> SqueezeBudget:
    """The squeeze friction needs against the squeeze the limits allow (see
    :func:`check_squeeze_budget` for the derivation)."""
    needed, when, stick_needed = _needs(scene, options)
    sensor_force, sensor_torque = sensor_limits(robot, options.sensor_limit)
    stick_allowed: list[dict[str, float]] = []
    for stick, contact in enumerate(scene.contacts):
        joints = robot.sticks[stick].ik(robot.tip_in_mount(stick, contact.touch))
        x = tree_coordinates(robot, stick, joints)
        f, up_the_rod = stick_function(robot, stick), ()
        if contact.along > 0.0:  # on the shaft: the contact's lever is shorter
            f, up_the_rod = shaft_stick_function(robot, stick), (contact.along,)
        normal = contact.normal
        g_eff = scene.base(0.0).rotation.T @ GRAVITY
        w0 = np.asarray(f(x, np.zeros(3), np.zeros(3), 0.0, normal, g_eff, *up_the_rod)[3])
        w1 = np.asarray(f(x, np.zeros(3), normal, 0.0, normal, g_eff, *up_the_rod)[3]) - w0
        w0, w1 = w0.ravel(), w1.ravel()
        here = {"damage force": scene.item.damage_force}
        for name, rows, limit in (
            ("sensor force", slice(0, 3), sensor_force),
            ("sensor torque", slice(3, 6), sensor_torque),
        ):
            per_newton = np.abs(w1[rows])
            room = limit - np.abs(w0[rows])
            with np.errstate(divide="ignore"):
                value = float(np.min(np.where(per_newton > 0, room / per_newton, np.inf)))
            here[name] = value
        stick_allowed.append(here)
    return SqueezeBudget(
        needed,
        when,
        (float(stick_needed[0]), float(stick_needed[1])),
        (stick_allowed[0], stick_allowed[1]),
    )


def lifted_loads(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The times [s] of the lifted knots and the force the sticks carry on the item at each,
    ``-m R^T (g - a_c)`` in the gripper frame [N], ``(K, 3)``."""
    item, lift = scene.item, scene.index("lift")
    bases = scene.knot_bases[lift:]
    loads = [
        -item.mass * base.rotation.T @ (GRAVITY - base.point_acceleration(scene.com_in_gripper))
        for base in bases
    ]
    return np.asarray(scene.times[lift:], dtype=float), np.array(loads)


def _needs(scene: Scene, options: GraspOptions) -> tuple[float, float, np.ndarray]:
    """The least larger normal force over the lifted knots [N], when [s], and each contact's
    least [N] (:class:`SqueezeBudget`'s ``needed``, ``when`` and ``stick_needed``)."""
    mu = scene.item.friction / options.friction_margin
    times, loads = lifted_loads(scene)
    normals = np.array([c.normal for c in scene.contacts])
    if np.linalg.norm(normals[0] + normals[1]) > 1e-9:  # not opposite: a linear programme
        return programme_needs(times, loads, normals, mu, options.min_squeeze)
    axis = normals[1]  # from stick 1 toward stick 0
    along = loads @ axis
    across = np.linalg.norm(loads - along[:, None] * axis, axis=1)
    # n0 - n1 = -along (the normals push along +-axis); the least n0 with
    # (n0 + n1) mu >= across and both at least min_squeeze
    lead = -along
    n0 = np.maximum.reduce(
        [0.5 * (across / mu + lead), lead + options.min_squeeze,
         np.full_like(lead, options.min_squeeze)]
    )  # fmt: skip
    larger = np.maximum(n0, n0 - lead)
    k = int(np.argmax(larger))
    needed, when = (float(larger[k]), float(times[k])) if larger[k] > 0.0 else (0.0, 0.0)
    return needed, when, np.maximum(0.0, [n0.max(), (n0 - lead).max()])


def programme_needs(times, loads, normals, mu: float, min_squeeze: float):
    """The least larger normal force over the lifted knots' ``loads`` ``(K, 3)`` [N], when
    (of ``times`` [s]), and each contact's least [N], for ``normals`` ``(2, 3)`` that are not
    opposite (a line above or below a round item's centre):
    :func:`~hashi_plan.primitives.grasp.hold.least_normal_forces` at the loads that span the
    others; ``inf`` where no forces carry one. Each least force is a linear programme's
    value, convex in the load it carries, so over the knots it is largest at a vertex of
    their loads' convex hull."""
    needed, when, stick_needed = 0.0, float(times[0]), np.zeros(2)
    for k in extreme_points(loads):
        larger, first, second = least_normal_forces(normals, loads[k], mu, min_squeeze)
        if not np.isfinite(larger):  # no forces carry it: the cones refuse, not the squeeze
            larger = first = second = np.inf
        stick_needed = np.maximum(stick_needed, (first, second))
        if larger > needed:
            needed, when = larger, float(times[k])
    return needed, when, stick_needed


def extreme_points(points: np.ndarray) -> np.ndarray:
    """The indices of ``points`` ``(K, d)`` that are vertices of their convex hull (every
    point where they span less than ``d`` dimensions' worth of it is reduced to the
    subspace they span first: a lift's loads lie on a line, a transport's in a plane)."""
    centred = points - points.mean(axis=0)
    _, values, directions = np.linalg.svd(centred, full_matrices=False)
    rank = int(np.sum(values > 1e-9 * max(1.0, float(values[0]) if len(values) else 1.0)))
    if rank == 0:
        return np.array([0])
    coordinates = centred @ directions[:rank].T
    if rank == 1:
        return np.unique([int(np.argmin(coordinates)), int(np.argmax(coordinates))])
    try:
        return ConvexHull(coordinates).vertices
    except QhullError:  # nearly flatter than the rank says: every point, to be sure
        return np.arange(len(points))


def check_squeeze_budget(robot: Robot, scene: Scene, options: GraspOptions) -> None:
    """Refuse in closed form a grasp whose friction needs more squeeze than the limits allow.

    Needed: once the support lets go, the sticks carry ``F = -m g_eff``. Its part across the
    grasp axis is carried by friction, at most ``(mu/s)(n0 + n1)``, and its part along the axis
    is ``n0 - n1``, so the larger normal force is at least ``(|F_perp| s / mu + |F_par|) / 2``;
    and, the smaller being at least ``min_squeeze``, at least ``|F_par| + min_squeeze`` (what
    binds when the line is vertical: the lower sock carries the weight and the upper's squeeze).
    Allowed: the squeeze at which the sensor torque (or force) of a pure normal force reaches its
    limit at the touching pose, the item's damage force. The allowance ignores the tangential
    forces' own sensor load, so it is an upper bound: a grasp refused here is impossible.

    Where the normals are not opposite (a cradle) the need is a linear programme's
    (:func:`~hashi_plan.primitives.grasp.hold.least_normal_forces`), and no forces at all may
    carry the load: the socks' least squeeze would push the item up out of a cradle whose
    normals tilt up further than its friction holds them down.

    Raises:
        PlanningError: naming the binding limit, the squeeze needed and the squeeze allowed;
            ``limit="friction cone"`` where no forces in the cones carry the load.
    """
    budget = squeeze_budget(robot, scene, options)
    if not np.isfinite(budget.needed):
        raise cone_refusal(scene, options, budget.when)
    _, limit, needed, value = budget.shortfall
    if needed > value:
        item = scene.item
        # the measuring range is not the sensors' strength: say how to plan past it
        past = limit == "sensor torque" and options.sensor_limit == "range"
        hint = " (its measuring range; sensor_limit='proof' plans past it)" if past else ""
        raise PlanningError(
            f"grasping {item.name} needs {needed:.3g} N squeeze at a contact (friction "
            f"{item.friction:g} with margin {options.friction_margin:g}, at t = "
            f"{budget.when:.2f} s); the {limit} limit allows {value:.3g} N{hint}",
            limit=limit,
            needed=needed,
            allowed=value,
        )


def cone_refusal(scene: Scene, options: GraspOptions, when: float) -> PlanningError:
    """The error of a grasp whose contacts' friction cones carry no forces that balance its
    load at ``when`` [s] (a cradle too steep for its friction, or its least squeeze)."""
    item = scene.item
    return PlanningError(
        f"no forces within the friction cones carry {item.name} on this line at t = "
        f"{when:.2f} s (friction {item.friction:g} with margin {options.friction_margin:g}, "
        f"each contact pressing at least {options.min_squeeze:g} N): its normals tilt too "
        "far for its friction",
        limit="friction cone",
    )
