"""Everything fixed about a flip before optimisation: where the item lies and where it is
pinched, the state the squeeze starts from, and the item's and the arm's motion
(:class:`~hashi_plan.primitives.flip.problem.FlipTrack`); and the refusals that need no solver."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, LimitError, PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.core.motion import min_jerk
from hashi_plan.primitives.core.parameters import check_weights
from hashi_plan.primitives.core.scene import GRAVITY, Scene, default_item_yaw, make_scene
from hashi_plan.primitives.core.setup import MAX_KNOTS
from hashi_plan.primitives.core.stick_model import tree_coordinates
from hashi_plan.primitives.flip.problem import ENDS, SOLVERS, STRATEGIES, FlipOptions, FlipTrack
from hashi_plan.primitives.flip.template import FLIP_WEIGHTS
from hashi_plan.primitives.flip.tumble import TumblePath, X, check_flip_axis, tumble_path
from hashi_plan.primitives.grasp.problem import scene_keywords
from hashi_plan.robot.model import Robot


@dataclass(frozen=True)
class FlipSetup:
    """A flip before optimisation.

    Attributes:
        scene: the item on the support and the contacts (gripper frame), as for a grasp.
        start: the squeeze's first state, gripper frame (socks touching, no force).
        path: the item's no-slip turn on the support, world frame.
        track: the item's and the arm's motion over the whole problem.
        line_offset: the grasp line's offset from the centre of mass [m].
    """

    scene: Scene
    start: dict
    path: TumblePath
    track: FlipTrack
    line_offset: float


def flip_setup(
    robot: Robot,
    item: Item,
    options: FlipOptions,
    *,
    tilt: float = 0.0,
    line_height: float | None = None,
    centre_xy: tuple[float, float] = (0.0, 0.0),
) -> FlipSetup:
    """Place the item and the contacts, lay out the turn and the arm's motion, and refuse in
    closed form what no forces can fix (:func:`check_geometry`).

    Args:
        tilt: the item's turn about the grasp line before the flip [rad] (0: lying as its file
            describes it; a second stroke starts from a quarter turn).
        line_height: the grasp line's height above the support [m]; ``None``: through the
            centre, raised as far as the socks need.
        centre_xy: where the item's centre rests, world x and y [m].

    Raises:
        InputError: a bad option. PlanningError: the item's axes or thickness do not suit the
            strategy, or a stick cannot reach.
    """
    check_options(options)
    grasp = options.grasp
    yaw = flip_yaw(item) if grasp.item_yaw is None else grasp.item_yaw
    r_wi0 = Rotation.from_euler("x", tilt).as_matrix() @ Rotation.from_euler("z", yaw).as_matrix()
    check_flip_axis(item, r_wi0)
    offset = options.line_offset
    if offset is None:
        offset = _default_offset(item, r_wi0, options)
    scene = make_scene(
        item,
        **scene_keywords(robot, grasp),
        item_yaw=yaw,
        dt=options.dt,
        motion_dt=options.dt,
        segments=(),
        line_offset=float(np.sign(options.angle)) * offset,
        tilt=tilt,
        line_height=line_height,
        centre_xy=centre_xy,
    )
    start = _touching_state(robot, scene)
    path = tumble_path(
        item,
        r_wi0,
        scene.com_world,
        grasp.support_height,
        angle=options.angle,
        duration=options.duration,
        dt=options.dt,
    )
    track = flip_track(path, start, options)
    check_geometry(robot, item, start, track, options)
    return FlipSetup(scene, start, path, track, float(offset))


def check_options(options: FlipOptions) -> None:
    """Refuse an unknown solver or ending, an angle out of range, a non-positive time.

    Raises:
        InputError: naming the option, its value and the valid choices or range.
    """
    grasp = options.grasp
    if grasp.container is not None or grasp.rack is not None:
        raise InputError("a flip turns the item on the open support: it takes no container or rack")
    if grasp.line_height is not None:
        raise InputError(
            f"a flip places its grasp lines itself: its grasp takes no line_height "
            f"(got {grasp.line_height * 1e3:g} mm)"
        )
    if grasp.wrist_tilt != 0.0 or grasp.strategy != "pinch" or grasp.shelf:
        raise InputError(
            f"a flip grasps with a level pinch: it takes no wrist tilt or strategy "
            f"{grasp.strategy!r}"
        )
    if options.solver not in SOLVERS:
        raise InputError(f"flip solver must be one of {SOLVERS}, got {options.solver!r}")
    if options.end not in ENDS:
        raise InputError(f"flip end must be one of {ENDS}, got {options.end!r}")
    if options.strategy not in STRATEGIES:
        raise InputError(f"flip strategy must be one of {STRATEGIES}, got {options.strategy!r}")
    if not 1e-3 <= abs(options.angle) <= np.pi:
        raise InputError(f"flip angle must be within 0.001..pi rad in size, got {options.angle}")
    for name in ("duration", "dt", "squeeze_time", "release_time", "lift_time"):
        value = getattr(options, name)
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"flip option {name} must be positive and finite, got {value} s")
    spans = options.duration + options.squeeze_time + options.release_time + options.lift_time
    if spans / options.dt > MAX_KNOTS:
        raise InputError(
            f"a flip of {spans:g} s at {options.dt:g} s knots has {spans / options.dt:.0f} "
            f"knots; at most {MAX_KNOTS}"
        )
    check_weights("flip", options.weights, FLIP_WEIGHTS)


def flip_yaw(item: Item) -> float:
    """The item's yaw on the support for a flip [rad]: a cylinder or capsule lying on its side
    with its axis along the grasp line, so that it rolls; otherwise the grasp's default."""
    if item.shape in ("cylinder", "capsule") and item.axis in ("x", "y"):
        return 0.0 if item.axis == "x" else 0.5 * np.pi
    return default_item_yaw(item)


def _default_offset(item: Item, r_wi0: np.ndarray, options: FlipOptions) -> float:
    """0 for a profile that rolls; for one that pivots, half its half-length across the line,
    if the contact faces stay normal to the line there (flat ends), else 0."""
    turn = np.sign(options.angle) * np.pi  # a half turn shows the corners of any stroke
    probe = tumble_path(item, r_wi0, np.zeros(3), 0.0, angle=turn, dt=options.duration)
    if len(probe.stages) == 1:
        return 0.0
    offset = 0.5 * item.support(r_wi0.T @ np.array([0.0, 1.0, 0.0]))
    origin = r_wi0.T @ np.array([0.0, np.sign(options.angle) * offset, 0.0])
    _, normal = item.surface_point(r_wi0.T @ X, origin=origin)
    return offset if abs(abs((r_wi0 @ normal)[0]) - 1.0) < 1e-9 else 0.0


def contact_joints(robot: Robot, scene: Scene, stick: int, where: str) -> np.ndarray:
    """Joints putting ``stick``'s sock at a contact's ``open``, ``pre`` or ``touch`` point."""
    tip = getattr(scene.contacts[stick], where)
    try:
        return robot.sticks[stick].ik(robot.tip_in_mount(stick, tip[None]))[0]
    except LimitError as err:
        raise PlanningError(f"stick {stick} cannot reach its {where} point: {err}") from err


def _touching_state(robot: Robot, scene: Scene) -> dict:
    """The squeeze's first knot in the gripper frame: socks touching, no force, the item
    resting (surface points in the item frame)."""
    r_wg = scene.motion.sample(0.0).rotation
    com, r_gi = scene.com_in_gripper, scene.item_rotation_in_gripper
    return {
        "r_wg": r_wg,
        "base": scene.motion.sample(0.0).position,
        "r_gi": r_gi,
        "centre": com,
        "surface": [r_gi.T @ (c.point - com) for c in scene.contacts],
        "force": [np.zeros(3), np.zeros(3)],
        "torsion": [0.0, 0.0],
        "support": -scene.item.mass * (r_wg.T @ GRAVITY),
        "x": [tree_coordinates(robot, k, contact_joints(robot, scene, k, "touch")) for k in (0, 1)],
        "gravity": r_wg.T @ GRAVITY,
    }


def flip_track(path: TumblePath, start: dict, options: FlipOptions) -> FlipTrack:
    """The item's motion in the gripper frame, and the arm's: at rest while the socks squeeze,
    the turn on the support with the arm carrying the grasp line along, then at rest while the
    squeeze is released (place), or while the support is unloaded before the arm lifts (hold;
    the first lift knot, at rest, is the hand-over)."""
    r_wg, base0 = start["r_wg"], start["base"]
    zero = np.zeros(3)
    line = 0.5 * (start["surface"][0] + start["surface"][1])  # its midpoint, item frame
    rows = []
    dt = options.dt
    squeeze = max(1, round(options.squeeze_time / dt))
    for k in range(squeeze):
        rows.append(_knot(path, 0, k * dt - squeeze * dt, "squeeze", line, r_wg, base0))
    for k in range(len(path.times)):
        rows.append(_knot(path, k, path.times[k], "flip" if k else "squeeze", line, r_wg, base0))

    def stay(phase: str, step: float, lifted: bool = False, arm=None) -> None:
        last = rows[-1]
        arm = arm or (last["base"], zero, zero)
        rows.append(
            {
                **last,
                "time": last["time"] + step,
                "phase": phase,
                "velocity": zero,
                "acceleration": zero,
                "omega": zero,
                "alpha": zero,
                "support": np.full((2, 3), np.nan) if lifted else last["support"],
                "base": arm[0],
                "base_velocity": arm[1],
                "base_acceleration": arm[2],
            }
        )

    for _ in range(round(options.release_time / dt)):
        stay("release" if options.end == "place" else "pick", dt)
    if options.end == "hold":
        count = max(2, round(options.lift_time / dt))
        lift_times = np.arange(count + 1) * options.lift_time / count
        rise = np.array([0.0, 0.0, options.lift])
        top = rows[-1]["base"]
        for j, (s, v, a) in enumerate(
            zip(*min_jerk(lift_times / lift_times[-1], lift_times[-1]), strict=True)
        ):
            arm = (top + s * rise, v * rise, a * rise)
            stay("lift", dt if j == 0 else lift_times[1], lifted=True, arm=arm)
    times = np.array([row["time"] for row in rows])
    stack = lambda key: np.array([row[key] for row in rows])  # noqa: E731
    return FlipTrack(
        times=times - times[0],
        phases=tuple(row["phase"] for row in rows),
        centre=stack("centre"),
        rotation=stack("rotation"),
        velocity=stack("velocity"),
        acceleration=stack("acceleration"),
        angular_velocity=stack("omega"),
        angular_acceleration=stack("alpha"),
        gravity=(GRAVITY - stack("base_acceleration")) @ r_wg,
        support=stack("support"),
        base_position=stack("base"),
        base_velocity=stack("base_velocity"),
        base_acceleration=stack("base_acceleration"),
        base_rotation=np.tile(r_wg, (len(rows), 1, 1)),
        released=options.end == "place",
    )


def _knot(path, k, time, phase, line, r_wg, base0) -> dict:
    """Knot ``k`` of the path in G, with the arm carrying the grasp line (item frame point
    ``line``) along: it moves as the line does, :math:`a = a_p + \\alpha\\times r +
    \\omega\\times(\\omega\\times r)`, :math:`r = R\\,u_{line}`. (The path's first knot, which
    the squeeze repeats, is at rest.)"""
    omega, alpha = path.rate[k] * X, path.spin[k] * X
    r = path.rotation[k] @ line
    r0 = path.rotation[0] @ line
    base = base0 + path.centre[k] + r - (path.centre[0] + r0)
    base_velocity = path.velocity[k] + np.cross(omega, r)
    base_acceleration = (
        path.acceleration[k] + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    )
    velocity = path.velocity[k] - base_velocity
    acceleration = path.acceleration[k] - base_acceleration
    return {
        "time": time,
        "phase": phase,
        "centre": r_wg.T @ (path.centre[k] - base),
        "rotation": r_wg.T @ path.rotation[k],
        "velocity": r_wg.T @ velocity,
        "acceleration": r_wg.T @ acceleration,
        "omega": r_wg.T @ omega,
        "alpha": r_wg.T @ alpha,
        "support": (path.support[k] - base) @ r_wg,
        "base": base,
        "base_velocity": base_velocity,
        "base_acceleration": base_acceleration,
    }


def check_geometry(
    robot: Robot, item: Item, start: dict, track: FlipTrack, options: FlipOptions
) -> None:
    """Refuse in closed form what no forces can fix: contact normals off the grasp line (the
    item would roll on the socks, which this strategy does not model), socks that the turn
    would bring down onto the support, and a turn that needs more support friction than the
    support has (:func:`support_friction_needed`).

    Raises:
        PlanningError: naming the limit and by how much.
    """
    r_wg = start["r_wg"]
    for u in start["surface"]:
        normal = r_wg @ start["r_gi"] @ item.normal_at(u)
        if abs(abs(normal[0]) - 1.0) > 1e-9:
            raise PlanningError(
                f"the {item.name}'s contact normals are not along its grasp line "
                f"(normal {np.round(normal, 3).tolist()}): turning it about the line would roll "
                "it on the socks, which this flip does not model",
                limit="flip axis",
            )
    lowest = options.grasp.support_height + robot.geometry.sock_radius
    lowest += options.grasp.support_clearance
    r = robot.geometry.sock_radius
    heights = []
    for k in range(len(track.times)):
        for u in start["surface"]:
            inward = track.rotation[k] @ -item.normal_at(u)
            tip = track.centre[k] + track.rotation[k] @ u - r * inward
            heights.append((track.base_position[k] + r_wg @ tip)[2])
    if min(heights) < lowest - 1e-9:
        k = int(np.argmin(heights)) // 2
        raise PlanningError(
            f"turning the {item.name} over would bring the socks to {min(heights) * 1e3:.1f} mm "
            f"above the support at t = {track.times[k]:.2f} s; they need "
            f"{lowest * 1e3:.1f} mm (sock radius and clearance): the item is too thin to be "
            "pinched on one line on both of its faces",
            limit="support clearance",
            needed=lowest,
            allowed=float(min(heights)),
        )
    needed, when = support_friction_needed(item, start, track, options)
    allowed = item.support_friction / options.grasp.friction_margin
    if needed > allowed:
        raise PlanningError(
            f"turning the {item.name} over by its grasp line needs the support's friction "
            f"coefficient (with margin) to be at least {needed:.3g} at t = {when:.2f} s; it is "
            f"{allowed:.3g}: pushed on that line, the item slides before it turns",
            limit="support friction",
            needed=needed,
            allowed=allowed,
        )


def support_friction_needed(
    item: Item, start: dict, track: FlipTrack, options: FlipOptions
) -> tuple[float, float]:
    r"""The least support friction coefficient any forces could turn the item with, and when
    it is needed [s]: a necessary condition, from the moment balance alone.

    The sticks push only on the grasp line L (their moment about it is the socks' torsion), so
    about the support point Q, with :math:`d = L - Q`, the support force S must satisfy
    :math:`(d\times S)_x = K = [(L - C)\times m(a - g) + \tau - I\alpha -
    \omega\times I\omega]_x`, the torsion :math:`\tau` at least the sliding drag of the least
    squeeze. With :math:`|S_y| \le \mu S_z` and :math:`S_z \ge S_{min}` unbounded above,
    :math:`K/S_z` takes the values between :math:`K/S_{min}` and 0, and needs to lie within
    :math:`\mu|d_z|` of :math:`d_y`. (Knots at rest, with a face down, are skipped.)
    """
    line = 0.5 * (start["surface"][0] + start["surface"][1])
    drag = 2.0 * item.torsional_friction * options.min_normal_force
    worst, when = 0.0, 0.0
    for k in range(len(track.times)):
        omega = track.angular_velocity[k]
        if not np.any(omega) or not np.all(np.isfinite(track.support[k])):
            continue
        r_gi, centre = track.rotation[k], track.centre[k]
        inertia = r_gi @ np.diag(item.inertia) @ r_gi.T
        lever = r_gi @ line
        load = item.mass * (track.acceleration[k] - track.gravity[k])
        euler = inertia @ track.angular_acceleration[k] + np.cross(omega, inertia @ omega)
        moment = np.cross(lever, load)[0] - np.sign(omega[0]) * drag - euler[0]  # G x = world x
        d = start["r_wg"] @ (centre + lever - track.support[k][0])  # world: S_z is up
        reach = (
            min(0.0, moment / options.min_support_force),
            max(0.0, moment / options.min_support_force),
        )
        closest = float(np.clip(d[1], *reach))
        if abs(closest) < 1e-15:  # 0 itself is not reached (it needs S_z without end)
            closest = np.sign(moment) * 1e-15
        needed = abs(closest - d[1]) / max(abs(d[2]), 1e-12)
        if needed > worst:
            worst, when = needed, float(track.times[k])
    return worst, when
