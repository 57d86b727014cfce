"""The grasp scene: where the item, the contacts and the gripper are, and the phase timeline.

World frame: z up, the support plane at ``z = support_height``. The item rests on it with its
centre of mass above the support and its z axis up, turned by ``item_yaw`` about z. The gripper
starts with its z axis down (``R = diag(1, -1, -1)``): its x axis, the line through the two
pivots, is the grasp axis and the world x axis. Stick 0 takes the contact on the item's -x side,
stick 1 on its +x side.

The contacts lie where the horizontal line along x through the grasp centre leaves the item. The
grasp centre is the centre of mass, raised only if the tip spheres would otherwise touch the
support (thin items such as sashimi). Gravity then has no moment about the grasp line at rest,
and the sock's torsional friction (soft finger) carries what moments transport adds.

An item in a container (:mod:`~hashi_plan.container`) is approached from above:
the open tips start over the rim and the arm lowers the gripper through the opening while they
close to the pre-grasp points, which the walls may bring nearer than ``open_distance``. A
``wrist_tilt`` turns the gripper, and with it the grasp line, about the horizontal axis across
the line (a quarter turn: the line vertical, stick 0 under the item); an item on a rack
(:mod:`~hashi_plan.rack`) is then approached along the sticks, the lower one in the rack's
slot.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hashi_plan.container import Container, check_item_fits, opening_along
from hashi_plan.errors import PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.core.motion import BaseMotion, BaseState, Segment
from hashi_plan.primitives.core.shelf import (
    Shelf,
    check_shelf_scene,
    on_shaft,
    shelf_centre,
    shelf_compliance,
)
from hashi_plan.rack import Rack, check_item_rests, rest_height

GRAVITY = np.array([0.0, 0.0, -9.81])
GRIPPER_DOWN = np.diag([1.0, -1.0, -1.0])
PHASES = ("approach", "close", "squeeze", "lift", "transport")


@dataclass(frozen=True)
class Contact:
    """One stick's planned contact, fixed in the gripper frame once closed.

    Attributes:
        point: contact point on the item surface, gripper frame [m].
        normal: unit normal into the item (the direction the stick pushes), gripper frame.
        tangents: two unit tangents completing a right-handed frame ``(t1, t2, normal)``.
        touch: tip sphere centre when touching with no force [m].
        pre: tip sphere centre at the end of the approach, ``gap`` back along the normal [m].
        open: tip sphere centre at the start [m].
        along: where the stick touches, up the rod from the tip [m]: 0 on the sock; on a
            shelf (:class:`~hashi_plan.primitives.core.shelf.Shelf`) the contact is on the
            rod's cylinder this far up, and ``touch`` is the tip of the rod lying along the
            gripper's z axis.
    """

    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    tangents: tuple[NDArray[np.float64], NDArray[np.float64]]
    touch: NDArray[np.float64]
    pre: NDArray[np.float64]
    open: NDArray[np.float64]
    along: float = 0.0

    def force(self, local):
        """Contact-frame force ``(t1, t2, n)`` components -> gripper frame [N] (NumPy or
        CasADi)."""
        basis = np.column_stack([self.tangents[0], self.tangents[1], self.normal])
        if isinstance(local, np.ndarray):
            return basis @ local
        import casadi as ca

        return ca.DM(basis) @ local


@dataclass(frozen=True)
class Scene:
    """Everything fixed about one grasp before optimisation.

    Attributes:
        item: the item.
        item_rotation: item-to-world rotation at rest.
        com_world: item centre of mass at rest, world [m].
        com_in_gripper: item centre of mass in the gripper frame (constant) [m].
        item_rotation_in_gripper: item-to-gripper rotation (constant).
        contacts: the two contacts (stick 0, stick 1).
        motion: the base motion over the whole plan (static until the lift, but for the
            arm's move into the grasp during the approach: into a container, along a rack).
        motion_start: time the motion's first segment starts [s] (the lift, or 0 when the
            arm moves during the approach).
        times: knot times [s], shape ``(K,)``.
        phases: phase name of each knot.
        support_height: world z of the support [m].
        container: the container the item sits in, if any.
        rack: the rack the item rests on, if any.
        take_up_start: when a shelf's take-up starts [s] (the arm raising the gripper, the
            item still on the rack, until the shelf carries it); ``None`` without one.
    """

    item: Item
    item_rotation: NDArray[np.float64]
    com_world: NDArray[np.float64]
    com_in_gripper: NDArray[np.float64]
    item_rotation_in_gripper: NDArray[np.float64]
    contacts: tuple[Contact, Contact]
    motion: BaseMotion
    motion_start: float
    times: NDArray[np.float64]
    phases: tuple[str, ...]
    support_height: float
    container: Container | None = None
    rack: Rack | None = None
    take_up_start: float | None = None

    def base(self, t: float) -> BaseState:
        """Gripper state at time ``t`` [s]."""
        return self.motion.sample(t - self.motion_start)

    @cached_property
    def knot_bases(self) -> tuple[BaseState, ...]:
        """The gripper's state at each knot (:meth:`base` at :attr:`times`), sampled once:
        the rows' data, the closed-form refusals and the plan's assembly all read it."""
        return tuple(self.base(t) for t in self.times)

    @property
    def arm_approaches(self) -> bool:
        """Whether the arm moves the gripper into the grasp during the approach (into a
        container, or along a rack's slot) while the item rests."""
        return self.container is not None or self.rack is not None

    def index(self, phase: str) -> int:
        """First knot of a phase."""
        return self.phases.index(phase)


def default_item_yaw(item: Item) -> float:
    """Yaw that puts the item's narrower horizontal side across the grasp axis [rad]."""
    return 0.5 * np.pi if item.dimensions[0] > item.dimensions[1] else 0.0


def make_scene(
    item: Item,
    *,
    sock_radius: float,
    tcp_in_gripper: NDArray[np.float64],
    item_yaw: float,
    support_height: float,
    support_clearance: float,
    open_distance: float,
    pre_gap: float,
    durations: dict[str, float],
    dt: float,
    motion_dt: float,
    segments: tuple[Segment, ...],
    grasp_yaw: float = 0.0,
    line_offset: float = 0.0,
    tilt: float = 0.0,
    line_height: float | None = None,
    centre_xy: tuple[float, float] = (0.0, 0.0),
    container: Container | None = None,
    wrist_tilt: float = 0.0,
    rack: Rack | None = None,
    shelf: Shelf | None = None,
    approach_along_line: bool = False,
) -> Scene:
    """Place the item, the contacts and the gripper; lay out the knots.

    Args:
        item: the item.
        sock_radius: tip sphere radius [m].
        tcp_in_gripper: where the grasp centre sits in the gripper frame [m].
        item_yaw: item yaw about the world z axis [rad].
        support_height: world z of the support [m].
        support_clearance: least gap between a tip sphere and the support [m].
        open_distance: how far back along the normal the tips start [m].
        pre_gap: gap left at the end of the approach [m].
        durations: ``approach``, ``close`` and ``squeeze`` durations [s].
        dt: knot spacing of the grasp phases [s].
        motion_dt: knot spacing while the base moves [s].
        segments: the base motion after the squeeze (lift, then any transport).
        grasp_yaw: yaw of the grasp line about the world z axis [rad]: the contacts are where
            the horizontal line at this yaw through the grasp centre leaves the item (0: the
            gripper's x axis, between the pivots).
        line_offset: the grasp line's horizontal offset from the centre of mass, across the
            line [m] (a flip grasps a long item off its centre).
        tilt: the item's turn about the world x axis after its yaw [rad], for an item resting
            on another face (a flip's second stroke starts from one); its centre is as high
            above the support as its lowest point is deep below it.
        line_height: the grasp line's height above the support [m]; ``None`` puts it through
            the centre of mass, raised only as far as the tip spheres need.
        centre_xy: where the centre of mass rests, world x and y [m].
        container: the container the item sits in (its floor the support), if any.
        wrist_tilt: the arm's turn of the gripper about the horizontal axis across the grasp
            line [rad], which tilts the line and the sticks alike (a quarter turn: the line
            vertical, stick 0 under the item).
        rack: the rack the item rests on (its rails' tops the support), if any: the lower
            stick may pass under the item, down to the floor beneath the rails.
        shelf: stick 0 carries the item on its shaft (the lift; a quarter turn off a rack
            only): the grasp centre moves for the item's lower face to rest on the rod along
            the gripper's z axis, and back up the sticks by half the contact's distance from
            the tip, so that the two platforms share the difference.
        approach_along_line: the tips close along the grasp line, not along the contacts'
            normals (a line below the centre of a round item, whose normals point up: along
            them the open tips would start under the touching ones, and nearer the support).
            On a convex item the sock so moved first touches it where it is to touch.

    Raises:
        PlanningError: the grasp line misses the item, puts the socks on the support, or the
            item or the open sticks do not fit in the container (naming the limit).
    """
    rot_item = (
        Rotation.from_euler("x", tilt).as_matrix() @ Rotation.from_euler("z", item_yaw).as_matrix()
    )
    down_in_item = rot_item.T @ np.array([0.0, 0.0, -1.0])
    com_world = np.array([*centre_xy, support_height + item.support(down_in_item)])
    if rack is not None:  # a curved item sinks into the slot, onto the rails' edges
        com_world[2] = support_height + rest_height(rack, item, rot_item, com_world)
    floor = support_height if rack is None else rack.floor(support_height)
    lowest = floor + sock_radius + support_clearance
    height = _line_height(com_world[2], line_height, support_height, lowest)
    level = np.array([np.cos(grasp_yaw), np.sin(grasp_yaw), 0.0])
    across = np.array([-level[1], level[0], 0.0])
    # the arm turns the gripper about the horizontal axis across the grasp line
    tilted = Rotation.from_rotvec(-wrist_tilt * across).as_matrix()
    r_wg = tilted @ GRIPPER_DOWN
    line = tilted @ level
    centre_world = com_world + [0.0, 0.0, height - com_world[2]] + line_offset * across
    along = 0.0
    if shelf is not None:
        check_shelf_scene(rack, wrist_tilt)
        tcp_in_gripper, along = shelf_centre(
            item, rot_item, r_wg, line, centre_world - com_world, tcp_in_gripper,
            shelf=shelf, sock_radius=sock_radius,
        )  # fmt: skip
    base_position = centre_world - r_wg @ tcp_in_gripper
    r_gi = r_wg.T @ rot_item
    com_g = r_wg.T @ (com_world - base_position)
    centre_item = rot_item.T @ (centre_world - com_world)
    if not item.contains(centre_item):
        raise PlanningError(
            f"the grasp line, {(centre_world[2] - support_height) * 1e3:.2f} mm above the support "
            f"and {line_offset * 1e3:.2f} mm off the centre, misses the {item.name}",
            limit="grasp line",
        )
    _check_fixtures(item, rot_item, com_world, container, rack)
    contacts = [
        _contact(
            item,
            rot_item.T @ (side * line),
            centre_item,
            r_gi,
            com_g,
            sock_radius=sock_radius,
            pre_gap=pre_gap,
            open_distance=open_distance,
            container=container,
            base_position=base_position,
            r_wg=r_wg,
            inward=r_wg.T @ (-side * line) if approach_along_line else None,
        )
        for side in (-1.0, 1.0)
    ]
    if shelf is not None:
        contacts[0] = on_shaft(contacts[0], along, shelf.geometry.stick_radius, sock_radius)

    if rack is None:
        _check_socks_over_support(contacts, r_wg, base_position, lowest)
    take_up = None
    if shelf is not None and shelf.load > 0.0:
        rise = shelf.load * shelf_compliance(shelf.geometry, item, along)
        take_up = Segment("translate", shelf.take_up_time, displacement=(0.0, 0.0, rise))
    shift = _arm_approach(
        contacts, r_wg, base_position, item, rot_item, com_world,
        container=container, rack=rack, support_height=support_height, sock_radius=sock_radius,
    )  # fmt: skip
    motion, motion_start = _base_motion(
        base_position, r_wg, durations, segments if take_up is None else (take_up, *segments),
        shift,
    )  # fmt: skip
    times, phases = _timeline(durations, segments, dt, motion_dt, take_up)
    return Scene(
        item=item,
        item_rotation=rot_item,
        com_world=com_world,
        com_in_gripper=com_g,
        item_rotation_in_gripper=r_gi,
        contacts=(contacts[0], contacts[1]),
        motion=motion,
        motion_start=motion_start,
        times=times,
        phases=phases,
        support_height=support_height,
        container=container,
        rack=rack,
        take_up_start=None if take_up is None else sum(durations[p] for p in PHASES[:3]),
    )


def _line_height(
    com_z: float, line_height: float | None, support_height: float, lowest: float
) -> float:
    """The grasp line's world height [m]: through the centre of mass (``line_height``
    ``None``), raised only if the tip spheres would touch the support, or ``line_height``
    over the support.

    Raises:
        PlanningError: ``line_height`` puts the socks on the support.
    """
    if line_height is None:
        return max(com_z, lowest)
    if line_height + support_height >= lowest:
        return support_height + line_height
    raise PlanningError(
        f"a grasp line {line_height * 1e3:.2f} mm above the support puts the socks on it: "
        f"it must be at least {(lowest - support_height) * 1e3:.2f} mm (sock radius and "
        "clearance)",
        limit="support clearance",
        needed=lowest - support_height,
        allowed=line_height,
    )


def _check_fixtures(
    item: Item,
    rot_item: NDArray,
    com_world: NDArray,
    container: Container | None,
    rack: Rack | None,
) -> None:
    """Refuse an item that does not fit its container or rest on its rack, or both fixtures.

    Raises:
        PlanningError: naming the limit.
    """
    if container is not None and rack is not None:
        raise PlanningError("an item sits in a container or on a rack, not both", limit="scene")
    if container is not None:
        check_item_fits(container, item, rot_item, com_world)
    if rack is not None:
        check_item_rests(rack, item, rot_item, com_world)


def _base_motion(
    base_position: NDArray,
    r_wg: NDArray,
    durations: dict[str, float],
    moves: tuple[Segment, ...],
    shift: NDArray | None,
) -> tuple[BaseMotion, float]:
    """The gripper's motion and when its first segment starts [s]: at rest at the grasp until
    ``moves`` (a take-up, the lift, the transport) after the squeeze, or first moved by
    ``shift`` [m] during the approach (the arm's move into the grasp) and held."""
    approach = durations["approach"]
    motion_start = approach + durations["close"] + durations["squeeze"]
    start = base_position
    if shift is not None:
        start = base_position - shift
        moves = (
            Segment("translate", approach, displacement=tuple(shift)),
            Segment("hold", motion_start - approach),
            *moves,
        )
        motion_start = 0.0
    return BaseMotion(tuple(start), tuple(map(tuple, r_wg)), moves), motion_start


def _contact(
    item: Item,
    direction_item: NDArray,
    centre_item: NDArray,
    r_gi: NDArray,
    com_g: NDArray,
    *,
    sock_radius: float,
    pre_gap: float,
    open_distance: float,
    container: Container | None,
    base_position: NDArray,
    r_wg: NDArray,
    inward: NDArray | None = None,
) -> Contact:
    """The contact where the ray from the grasp centre along ``direction_item`` (item frame)
    leaves the item, in the gripper frame: its frame, the touching tip, the pre-grasp and open
    tips (the open one as near as a container's walls allow), these back from the touching one
    along ``inward`` (gripper frame, unit), by default the normal."""
    point_item, outward_item = item.surface_point(direction_item, origin=centre_item)
    point = r_gi @ point_item + com_g
    normal = -(r_gi @ outward_item)
    helper = [0.0, 1.0, 0.0] if abs(normal[1]) < 0.9 else [1.0, 0.0, 0.0]
    t1 = np.cross(normal, helper)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    touch = point - sock_radius * normal
    inward = normal if inward is None else inward
    opening = open_distance
    if container is not None:
        opening = opening_along(
            container, base_position + r_wg @ touch, r_wg @ inward,
            sock_radius=sock_radius, pre_gap=pre_gap, wanted=open_distance,
        )  # fmt: skip
    return Contact(
        point, normal, (t1, t2), touch, touch - pre_gap * inward, touch - opening * inward
    )


def _arm_approach(
    contacts: list[Contact],
    r_wg: NDArray,
    base_position: NDArray,
    item: Item,
    rot_item: NDArray,
    com_world: NDArray,
    *,
    container: Container | None,
    rack: Rack | None,
    support_height: float,
    sock_radius: float,
) -> NDArray[np.float64] | None:
    """The arm's move into the grasp during the approach [m], world, or ``None`` (it waits at
    the grasp): along the sticks onto a rack, the sticks starting with their socks the rack's
    margin short of the item's near side; down into a container, the open socks starting the
    margin over the rim."""
    if rack is not None:
        along = r_wg[:, 2]  # the sticks' direction, pivot to tip
        near = com_world @ along - item.support(rot_item.T @ -along)
        first = min((base_position + r_wg @ c.open) @ along for c in contacts)
        return max(0.0, first - near + sock_radius + rack.margin) * along
    if container is not None:
        lowest_touch = min(base_position[2] + (r_wg @ c.touch)[2] for c in contacts)
        over = container.rim(support_height) + container.margin + sock_radius
        return np.array([0.0, 0.0, -max(0.0, over - lowest_touch)])
    return None


def _timeline(
    durations: dict[str, float],
    segments: tuple[Segment, ...],
    dt: float,
    motion_dt: float,
    take_up: Segment | None = None,
) -> tuple[NDArray[np.float64], tuple[str, ...]]:
    """The knot times [s] and phases: the approach, close and squeeze at ``dt`` (a shelf's
    take-up too, the item still on the support: squeeze), then the lift (the first segment)
    and the transport (the rest) at ``motion_dt``, and the last knot."""
    times, phases = [], []
    start = 0.0
    spans = [(phase, durations[phase]) for phase in PHASES[:3]]
    if take_up is not None:
        spans.append(("squeeze", take_up.duration))
    for phase, duration in spans:
        n = max(1, round(duration / dt))
        times += list(start + np.arange(n) * duration / n)
        phases += [phase] * n
        start += duration
    for i, segment in enumerate(segments):
        n = max(1, round(segment.duration / motion_dt))
        times += list(start + np.arange(n) * segment.duration / n)
        phases += ["lift" if i == 0 else "transport"] * n
        start += segment.duration
    times.append(start)
    phases.append(phases[-1])
    return np.array(times), tuple(phases)


def _check_socks_over_support(
    contacts: list[Contact], r_wg: NDArray, base_position: NDArray, lowest: float
) -> None:
    """Refuse a touch that puts a sock into the support (an orthogonal grasp of an item on a
    flat support: the lower stick would have to be under it).

    Raises:
        PlanningError: ``limit="support clearance"``, naming how deep.
    """
    for stick, contact in enumerate(contacts):
        z = float(base_position[2] + (r_wg @ contact.touch)[2])
        if z < lowest - 1e-12:
            raise PlanningError(
                f"stick {stick}'s sock would touch the item {(lowest - z) * 1e3:.2f} mm below "
                "the lowest its centre may go over the support: a grasp with the sticks under "
                "the item needs room beneath it (a rack)",
                limit="support clearance",
                needed=lowest,
                allowed=z,
            )
