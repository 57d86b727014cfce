"""The grasp's closed-form necessary conditions: a squeeze along the grasp line inside the
friction cones, and the squeeze friction needs against the squeeze the limits allow.

``plan_grasp`` refuses by them before it builds anything, and the feasibility query
(:mod:`hashi_plan.primitives.grasp.feasibility`) answers by them without a solve: one set of
formulas for both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hashi_plan.errors import PlanningError
from hashi_plan.primitives.core.scene import GRAVITY, Scene
from hashi_plan.primitives.core.stick_model import stick_function, tree_coordinates
from hashi_plan.primitives.grasp.problem import GraspOptions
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


@dataclass(frozen=True)
class SqueezeBudget:
    """The squeeze a grasp needs at a contact, and what each limit allows [N].

    Attributes:
        needed: the least larger normal force friction needs, over the lifted knots [N].
        when: the time it is needed at [s].
        allowed: the squeeze each limit allows at the touching pose, by the limit's name
            (``"damage force"``, ``"sensor force"``, ``"sensor torque"``) [N].
    """

    needed: float
    when: float
    allowed: dict[str, float]

    @property
    def binding(self) -> tuple[str, float]:
        """The tightest limit and the squeeze it allows [N]."""
        return min(self.allowed.items(), key=lambda kv: kv[1])


def squeeze_budget(robot: Robot, scene: Scene, options: GraspOptions) -> SqueezeBudget:
    """The squeeze friction needs against the squeeze the limits allow (see
    :func:`check_squeeze_budget` for the derivation)."""
    item = scene.item
    mu = item.friction / options.friction_margin
    axis = scene.contacts[1].normal
    needed, when = 0.0, 0.0
    for k, (t, base) in enumerate(zip(scene.times, scene.knot_bases, strict=True)):
        if k < scene.index("lift"):
            continue
        load = (
            -item.mass * base.rotation.T @ (GRAVITY - base.point_acceleration(scene.com_in_gripper))
        )
        along = float(load @ axis)
        across = float(np.linalg.norm(load - along * axis))
        value = max(0.5 * (across / mu + abs(along)), abs(along) + options.min_squeeze)
        if value > needed:
            needed, when = value, float(t)
    sensor_force, sensor_torque = sensor_limits(robot, options.sensor_limit)
    allowed = {"damage force": item.damage_force}
    for stick in (0, 1):
        joints = robot.sticks[stick].ik(robot.tip_in_mount(stick, scene.contacts[stick].touch))
        x = tree_coordinates(robot, stick, joints)
        f = stick_function(robot, stick)
        normal = scene.contacts[stick].normal
        g_eff = scene.base(0.0).rotation.T @ GRAVITY
        w0 = np.asarray(f(x, np.zeros(3), np.zeros(3), 0.0, normal, g_eff)[3]).ravel()
        w1 = np.asarray(f(x, np.zeros(3), normal, 0.0, normal, g_eff)[3]).ravel() - w0
        for name, rows, limit in (
            ("sensor force", slice(0, 3), sensor_force),
            ("sensor torque", slice(3, 6), sensor_torque),
        ):
            per_newton = np.abs(w1[rows])
            room = limit - np.abs(w0[rows])
            with np.errstate(divide="ignore"):
                value = float(np.min(np.where(per_newton > 0, room / per_newton, np.inf)))
            allowed[name] = min(allowed.get(name, np.inf), value)
    return SqueezeBudget(needed, when, allowed)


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

    Raises:
        PlanningError: naming the binding limit, the squeeze needed and the squeeze allowed.
    """
    budget = squeeze_budget(robot, scene, options)
    limit, value = budget.binding
    if budget.needed > value:
        item = scene.item
        # the measuring range is not the sensors' strength: say how to plan past it
        past = limit == "sensor torque" and options.sensor_limit == "range"
        hint = " (its measuring range; sensor_limit='proof' plans past it)" if past else ""
        raise PlanningError(
            f"grasping {item.name} needs {budget.needed:.3g} N squeeze at a contact (friction "
            f"{item.friction:g} with margin {options.friction_margin:g}, at t = "
            f"{budget.when:.2f} s); the {limit} limit allows {value:.3g} N{hint}",
            limit=limit,
            needed=budget.needed,
            allowed=value,
        )
