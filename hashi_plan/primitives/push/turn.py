r"""A push that turns the item: both socks on its trailing face, the item on an arc.

Pushed by one sock through its centre of mass the item translates; to turn it, both socks
press on its trailing face, ``spread`` either side of the line through the centre of mass,
and the arm carries them along the item's planned path and heading (the gripper then moves
with the item as one body). The path is an arc that starts along the push's direction and
turns the item with its tangent, so that the socks keep pushing along their face's normal;
the support's friction and the socks' forces on it are
:mod:`~hashi_plan.primitives.push.friction`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hashi_plan.errors import PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.push.friction import footprint, sliding_friction, sock_forces


@dataclass(frozen=True)
class TurningPush:
    """A push that turns the item, every number it needs at every knot (world frame, SI).

    Attributes:
        item: the item; item_rotation: its rotation at rest (item to world).
        direction: the unit heading the push starts in (its trailing face's normal, within
            the socks' cone); turn: the heading change [rad].
        times, phases: the knots' times [s] and phases.
        com, velocity, acceleration: the centre of mass's ``(K, 3)`` [m, m/s, m/s^2].
        turned, omega, alpha: the heading from rest [rad], its rate and acceleration ``(K,)``.
        points, normal: both contacts on the undeformed item at rest ``(2, 3)`` [m] and the
            face's inward normal there ``(3,)``.
        forces: each sock's force on the item ``(2, K, 3)`` [N].
        support_force: the support's ``(K, 3)`` [N]; support_point: where its resultant acts
            (the pressure centre) ``(K, 3)`` [m]; support_torque: its moment about the
            vertical beyond that ``(K, 3)`` [N m].
        tip_height: the tip centres' height over the support [m].
    """

    item: Item
    item_rotation: NDArray[np.float64]
    direction: NDArray[np.float64]
    turn: float
    times: NDArray[np.float64]
    phases: tuple[str, ...]
    com: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    turned: NDArray[np.float64]
    omega: NDArray[np.float64]
    alpha: NDArray[np.float64]
    points: NDArray[np.float64]
    normal: NDArray[np.float64]
    forces: NDArray[np.float64]
    support_force: NDArray[np.float64]
    support_point: NDArray[np.float64]
    support_torque: NDArray[np.float64]
    tip_height: float


def rotate_z(vectors: NDArray, angle) -> NDArray[np.float64]:
    """``vectors`` ``(..., 3)`` turned by ``angle`` [rad] (a scalar or one per row) about z."""
    c, s = np.cos(angle), np.sin(angle)
    v = np.asarray(vectors, dtype=float)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(np.broadcast_arrays(c * x - s * y, s * x + c * y, z + 0.0 * c), axis=-1)


#: The widest a turning push sets its socks apart, each from the line through the centre of
#: mass [m]: the pivots are 40 mm apart, and the sticks then lean 4 degrees out.
MAX_SPREAD = 0.030


def build_turning_push(
    item: Item, options, distance: float, *, sock_radius: float, layout
) -> TurningPush:
    """The push of ``item`` that starts along ``options.direction`` and turns it by
    ``options.turn`` on an arc whose chord is ``distance`` [m] (see the module docstring);
    nothing solved.

    Args:
        options: the :class:`~hashi_plan.primitives.push.problem.PushOptions`.
        layout: ``(com0, rot_item, origin, times, phases, s, ds, dds)`` of the push
            (:func:`~hashi_plan.primitives.push.problem.push_layout`): the item at rest, the
            contact height's origin from the centre of mass, the knots and the path's law.

    Raises:
        PlanningError: the face too narrow for two socks, a contact off its cone, a turn
            that needs a sock to pull (``limit="friction cone"``), or one that tips the item.
    """
    com0, rot_item, origin, times, phases, s, ds, dds = layout
    d = np.array([np.cos(options.direction), np.sin(options.direction), 0.0])  # the start
    points, normal = trailing_contacts(item, rot_item, com0, origin, d, options, sock_radius)
    face = footprint(item, float(np.arctan2(rot_item[1, 0], rot_item[0, 0])))
    m, g = item.mass, 9.81
    moving = ds > 0.0
    com, velocity, acceleration = arc_path(
        com0, options.direction, options.turn, distance, s, ds, dds
    )
    turned, omega, alpha = options.turn * s, options.turn * ds, options.turn * dds
    inertia_z = float((rot_item @ np.diag(item.inertia) @ rot_item.T)[2, 2])
    mu = item.friction / options.friction_margin
    forces = np.zeros((2, len(times), 3))
    support = np.tile([0.0, 0.0, m * g], (len(times), 1))
    torque = np.zeros((len(times), 3))
    for k in range(len(times)):
        friction, moment = np.zeros(2), 0.0
        if moving[k]:
            friction, moment = sliding_friction(
                face, velocity[k, :2], omega[k], item.support_friction * m * g, turned[k]
            )
        levers = rotate_z(points - com0, turned[k])[:, :2]
        n_k = rotate_z(normal, turned[k])
        needed = m * acceleration[k, :2] - friction
        lam, tau = sock_forces(levers, n_k[:2], needed, inertia_z * alpha[k] - moment, mu)
        t_k = np.array([-n_k[1], n_k[0], 0.0])
        forces[:, k] = lam[:, None] * n_k + tau[:, None] * t_k
        support[k, :2] = friction
        torque[k, 2] = moment
    bottom = com0[2] - item.support(rot_item.T @ np.array([0.0, 0.0, -1.0]))
    lever = points[0][2] - bottom
    push_h = forces.sum(axis=0)
    offset = (lever * push_h - (com0[2] - bottom) * m * acceleration) / (m * g)
    offset[:, 2] = 0.0
    _check_tipping(item, rot_item, turned, offset)
    # the resultant at the pressure centre; the rest of the friction's moment a torque
    torque[:, 2] -= offset[:, 0] * support[:, 1] - offset[:, 1] * support[:, 0]
    support_point = com + offset
    support_point[:, 2] = bottom
    return TurningPush(
        item=item,
        item_rotation=rot_item,
        direction=d,
        turn=float(options.turn),
        times=times,
        phases=phases,
        com=com,
        velocity=velocity,
        acceleration=acceleration,
        turned=turned,
        omega=omega,
        alpha=alpha,
        points=points,
        normal=normal,
        forces=forces,
        support_force=support,
        support_point=support_point,
        support_torque=torque,
        tip_height=float(points[0][2] - bottom),
    )


def trailing_contacts(
    item: Item, rot_item: NDArray, com0: NDArray, origin: NDArray, d: NDArray, options, radius
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Where the two socks touch the item's trailing face at rest ``(2, 3)`` [m], world, and
    the face's inward normal there: ``spread`` either side of the line along ``d`` through
    the contact height's ``origin`` (from the centre of mass ``com0``).

    Raises:
        PlanningError: the face too narrow for the socks, round there (``limit="push
            turn"``), or its normal outside the socks' cone about ``d`` (``limit="friction
            cone"``).
    """
    across = np.array([-d[1], d[0], 0.0])
    width = item.support(rot_item.T @ across)
    spread = options.spread
    if spread is None:
        spread = min(width - radius - 0.002, MAX_SPREAD)
    if spread <= 0.0 or spread + radius > width:
        raise PlanningError(
            f"the {item.name}'s trailing face reaches {width * 1e3:.1f} mm either side: two "
            f"socks {max(spread, 0.0) * 1e3:.1f} mm out do not fit on it",
            limit="push turn",
        )
    points, normals = [], []
    for side in (-1.0, 1.0):
        start = rot_item.T @ (origin + side * spread * across)
        point_item, outward = item.surface_point(rot_item.T @ -d, origin=start)
        points.append(com0 + rot_item @ point_item)
        normals.append(-(rot_item @ outward))
    apart = float(np.degrees(np.arccos(np.clip(normals[0] @ normals[1], -1.0, 1.0))))
    if apart > 1e-6:
        raise PlanningError(
            f"the {item.name}'s trailing side is round where the socks would touch it (their "
            f"normals {apart:.1f} deg apart): a turning push needs a flat face",
            limit="push turn",
        )
    cone = np.arctan(item.friction / options.friction_margin)
    off = float(np.arccos(np.clip(normals[0] @ d, -1.0, 1.0)))
    if off >= cone:
        raise PlanningError(
            f"the {item.name}'s trailing face meets the push {np.degrees(off):.1f} deg off its "
            f"normal, outside the socks' friction cone ({np.degrees(cone):.1f} deg)",
            limit="friction cone",
            needed=off,
            allowed=cone,
        )
    return np.array(points), normals[0]


def arc_path(com0, start: float, turn: float, chord: float, s, ds, dds):
    """The centre of mass on the arc that starts along the heading ``start`` [rad], turns by
    ``turn`` [rad] (the item turning with its tangent, so the socks keep pushing along their
    face's normal) and has the chord ``chord`` [m]: positions, velocities and accelerations
    ``(K, 3)`` at the path's law ``s`` (and its rate [1/s] and acceleration [1/s^2])."""
    length = chord * (0.5 * turn) / np.sin(0.5 * turn)  # the arc's
    heading = start + turn * s
    tangent = np.column_stack([np.cos(heading), np.sin(heading), np.zeros_like(s)])
    inward = np.column_stack([-tangent[:, 1], tangent[:, 0], np.zeros_like(s)])
    radius = length / turn
    position = com0 + radius * np.column_stack(
        [np.sin(heading) - np.sin(start), np.cos(start) - np.cos(heading), np.zeros_like(s)]
    )
    velocity = (length * ds)[:, None] * tangent
    acceleration = (length * dds)[:, None] * tangent + (length * turn * ds**2)[:, None] * inward
    return position, velocity, acceleration


def _check_tipping(item: Item, rot_item: NDArray, turned: NDArray, offset: NDArray) -> None:
    """Refuse a push whose support's pressure centre leaves the resting face.

    Raises:
        PlanningError: ``limit="tipping"``.
    """
    for k in np.flatnonzero(np.linalg.norm(offset, axis=1) > 0.0):
        local = rot_item.T @ rotate_z(offset[k], -turned[k])
        local[2] = 0.0
        if not item.contains(local):
            raise PlanningError(
                f"the push tips the {item.name} over: its support moves "
                f"{np.linalg.norm(offset[k]) * 1e3:.1f} mm from the centre of mass, off its face",
                limit="tipping",
            )
