r"""The push: one sock moves the item across the support by a given distance, quasi-static.

The item slides on the support; the arm carries the gripper along the push while the pushing
stick holds its tip at the item's trailing side and the other stick stands clear above it.
Where to push: the horizontal line through the centre of mass along the push leaves the item
at the contact (at the tip's lowest height over the support, where the push tips it least),
so the push has no moment about the vertical and the item translates.

**Mechanics** (world frame, the push direction :math:`d`, the item's path
:math:`c(t) = c_0 + D\,s(t)\,d` with the minimum-jerk law :math:`s`): the support's normal
force is the weight, :math:`N = m g`; its friction slides, :math:`-\mu_s N\,d` while the item
moves (none at the ends, at rest), so the sock pushes

.. math:: f = m\,\ddot c + \mu_s m g\,d \quad (\dot c \ne 0),

along the contact normal (no tangential part: the contact's friction cone holds it). The
friction at the support and the push at the contact's height tilt the item forward; the
support's resultant moves forward of the centre of mass by

.. math:: e = \frac{(z_p - z_b)\, f\cdot d - b\, m\, \ddot c \cdot d}{N}

(:math:`z_p` the contact's height, :math:`z_b` the item's bottom, :math:`b` the centre of
mass over it: the moment balance about the centre of mass), and the item would tip over once
:math:`e` left its footprint: refused.

:func:`build_push` is pure: it returns the :class:`PushProblem` (the geometry, the path and the
forces at every knot) for :func:`~hashi_plan.primitives.push.solve.plan_push` to place the
sticks on by their closed-form IK.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.core.scene import GRAVITY, default_item_yaw
from hashi_plan.primitives.grasp.options import GraspOptions

#: The push's phases in order, and their names in the plan file.
PHASES = ("approach", "push", "retreat")
#: The longest push [m]: the support's extent is not modelled, and a push longer than a
#: tray's 200 mm is taken as a mistake in the request rather than planned off its edge.
MAX_DISTANCE = 0.2


@dataclass(frozen=True)
class PushOptions:
    """Options of the push (SI units).

    Attributes:
        direction: the push's heading in the world, about z [rad] (0: world +x): the chord
            of the centre of mass's path.
        turn: the item's heading change over the push [rad], within +-90 degrees: 0, one
            sock through the centre of mass; else both socks on the trailing face
            (:mod:`~hashi_plan.primitives.push.turn`).
        spread: a turning push's socks' offset either side of the line through the centre
            of mass [m] (``None``: as wide as the face allows, up to 30 mm).
        duration: the push's duration [s]; approach, retreat: the tip's to and from the item.
        standoff: how far from the contact the tip starts and ends, along the normal [m].
        dt: knot spacing [s].
        friction_margin: the contact's friction cone is the item's friction over it.
        raise_idle: how far above the pushing stick's platform the other one stands [m]: its
            tip clear over the item.
        grasp: the item's pose and the support (``item_yaw``, ``support_height``,
            ``support_clearance``), as a grasp's.
    """

    direction: float = 0.0
    turn: float = 0.0
    spread: float | None = None
    duration: float = 2.0
    approach: float = 0.5
    retreat: float = 0.3
    standoff: float = 0.008
    dt: float = 0.05
    friction_margin: float = 2.0
    raise_idle: float = 0.030
    grasp: GraspOptions = field(default_factory=GraspOptions)


def check_push(options: PushOptions, distance: float) -> None:
    """Refuse a push no plan can be built for, before any work.

    Raises:
        InputError: a number not finite or out of its range (naming it, its value and unit),
            or a container, rack or wrist tilt in its grasp options.
    """
    if not (np.isfinite(distance) and 0.0 < distance <= MAX_DISTANCE):
        raise InputError(
            f"push distance must lie in (0, {MAX_DISTANCE * 1e3:.0f}] mm, got {distance * 1e3!r} mm"
        )
    for name in ("duration", "approach", "retreat", "standoff", "dt", "raise_idle"):
        value = getattr(options, name)
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"push option {name} must be positive, got {value!r}")
    if not (np.isfinite(options.friction_margin) and options.friction_margin >= 1.0):
        raise InputError(f"push friction_margin must be >= 1, got {options.friction_margin!r}")
    for name in ("direction", "turn"):
        if not np.isfinite(getattr(options, name)):
            raise InputError(f"push {name} must be finite, got {getattr(options, name)!r} rad")
    grasp = options.grasp
    if grasp.container is not None or grasp.rack is not None or grasp.wrist_tilt != 0.0:
        raise InputError(
            "a push slides the item on the open support: it takes no container, rack or wrist tilt"
        )
    if abs(options.turn) > 0.5 * np.pi:
        raise InputError(f"push turn must lie within +-90 deg, got {np.degrees(options.turn):g}")
    if options.spread is not None and not (np.isfinite(options.spread) and options.spread > 0):
        raise InputError(f"push spread must be positive, got {options.spread * 1e3:g} mm")


@dataclass(frozen=True)
class PushProblem:
    """One push, every number it needs at every knot (world frame, SI).

    Attributes:
        item: the item; item_rotation: its rotation at rest (item to world).
        stick: the pushing stick: stick 0, behind the item, the gripper's x axis along the
            push.
        direction: the push's unit direction.
        times: knot times [s]; phases: each knot's phase.
        com: the centre of mass at each knot ``(K, 3)`` [m]; velocity, acceleration: its.
        contact_point: the contact on the undeformed item at rest [m] (it moves with it).
        normal: the contact's unit normal into the item.
        force: the sock's force on the item at each knot ``(K, 3)`` [N].
        support_force: the support's ``(K, 3)`` [N]; support_point: where it acts [m].
        offset: the support's resultant ahead of the centre of mass at each knot [m].
        tip_height: the tip centre's height over the support [m].
    """

    item: Item
    item_rotation: NDArray[np.float64]
    stick: int
    direction: NDArray[np.float64]
    times: NDArray[np.float64]
    phases: tuple[str, ...]
    com: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    contact_point: NDArray[np.float64]
    normal: NDArray[np.float64]
    force: NDArray[np.float64]
    support_force: NDArray[np.float64]
    support_point: NDArray[np.float64]
    offset: NDArray[np.float64]
    tip_height: float


def build_push(
    item: Item, options: PushOptions, distance: float, *, sock_radius: float
) -> PushProblem:
    """The push of ``item`` by ``distance`` [m] (see the module docstring); nothing solved.

    Raises:
        InputError, PlanningError: as :func:`check_push`; the contact's normal outside its
            friction cone about the push (``limit="friction cone"``); the push tipping the
            item (``limit="tipping"``).
    """
    com0, rot_item, origin, times, phases, s, ds, dds = push_layout(
        item, options, distance, sock_radius=sock_radius
    )
    bottom = com0[2] - options.grasp.support_height
    d = np.array([np.cos(options.direction), np.sin(options.direction), 0.0])
    point_item, outward = item.surface_point(rot_item.T @ -d, origin=rot_item.T @ origin)
    point, normal = com0 + rot_item @ point_item, -(rot_item @ outward)
    cone = np.arctan(item.friction / options.friction_margin)
    off = float(np.arccos(np.clip(normal @ d, -1.0, 1.0)))
    if off >= cone:
        raise PlanningError(
            f"the {item.name}'s side meets the push {np.degrees(off):.1f} deg off its normal, "
            f"outside the sock's friction cone ({np.degrees(cone):.1f} deg)",
            limit="friction cone",
            needed=off,
            allowed=cone,
        )
    m, g = item.mass, float(np.linalg.norm(GRAVITY))
    com = com0 + distance * s[:, None] * d
    velocity = distance * ds[:, None] * d
    acceleration = distance * dds[:, None] * d
    sliding = (ds > 0.0)[:, None]
    friction = np.where(sliding, item.support_friction * m * g * d, 0.0)
    force = m * acceleration + friction  # the sock's, along d
    support = m * (acceleration - GRAVITY) - force
    # moments about the centre of mass (about the horizontal across the push): the push at
    # the contact's height, the support's friction at the bottom, its normal force ahead
    lever = point[2] - (com0[2] - bottom)  # the contact over the item's bottom
    offset = (lever * (force @ d) - bottom * m * (acceleration @ d)) / (m * g)
    reach = item.support(rot_item.T @ d)
    if offset.max() > reach:
        raise PlanningError(
            f"the push tips the {item.name} over: its support moves {offset.max() * 1e3:.1f} mm "
            f"ahead of the centre of mass, past the {reach * 1e3:.1f} mm its footprint reaches",
            limit="tipping",
            needed=float(offset.max()),
            allowed=reach,
        )
    support_point = com - bottom * np.array([0.0, 0.0, 1.0]) + offset[:, None] * d
    return PushProblem(
        item=item,
        item_rotation=rot_item,
        stick=0,
        direction=d,
        times=times,
        phases=phases,
        com=com,
        velocity=velocity,
        acceleration=acceleration,
        contact_point=point,
        normal=normal,
        force=force,
        support_force=support,
        support_point=support_point,
        offset=offset,
        tip_height=float(origin[2] + bottom),
    )


def push_layout(item: Item, options: PushOptions, distance: float, *, sock_radius: float):
    """What every push lays out first: the item at rest (its centre of mass ``(3,)`` [m] and
    rotation), the contacts' height as an origin from the centre of mass (world axes) [m],
    the knots (times [s], phases) and the path's minimum-jerk law at them (``s``, its rate
    [1/s] and acceleration [1/s^2], zero off the push).

    Raises:
        InputError: as :func:`check_push`.
        PlanningError: a sock at its height passes over the item (``limit="support
            clearance"``).
    """
    check_push(options, distance)
    grasp = options.grasp
    yaw = default_item_yaw(item) if grasp.item_yaw is None else grasp.item_yaw
    rot_item = Rotation.from_euler("z", yaw).as_matrix()
    bottom = item.support(rot_item.T @ np.array([0.0, 0.0, -1.0]))
    com0 = np.array([0.0, 0.0, grasp.support_height + bottom])
    height = sock_radius + grasp.support_clearance  # the tip centre over the support
    origin = np.array([0.0, 0.0, grasp.support_height + height]) - com0  # world, from the COM
    if not item.contains(rot_item.T @ origin):
        raise PlanningError(
            f"the {item.name} is {2 * bottom * 1e3:.1f} mm high: a sock {height * 1e3:.1f} mm "
            "over the support passes over it",
            limit="support clearance",
        )
    times, phases = _timeline(options)
    tau = np.clip((times - options.approach) / options.duration, 0.0, 1.0)
    s, ds, dds = min_jerk(tau, options.duration)
    pushing = np.array([p == "push" for p in phases])
    return com0, rot_item, origin, times, phases, s, *np.where(pushing, [ds, dds], 0.0)


def _timeline(options: PushOptions) -> tuple[NDArray[np.float64], tuple[str, ...]]:
    """Knot times [s] and phases: the approach, the push, the retreat, and the last knot."""
    times, phases, start = [], [], 0.0
    for phase, duration in zip(
        PHASES, (options.approach, options.duration, options.retreat), strict=True
    ):
        n = max(1, round(duration / options.dt))
        times += list(start + np.arange(n) * duration / n)
        phases += [phase] * n
        start += duration
    return np.array([*times, start]), (*phases, phases[-1])
