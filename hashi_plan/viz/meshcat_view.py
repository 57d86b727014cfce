"""Playback in meshcat: the robot, the item, the support, forces, sensor gauges and tip trails.

:func:`draw_frames` puts a :class:`~hashi_plan.viz.frames.Frames` into a meshcat viewer as
objects and one animation (meshcat's time slider plays it). What is drawn:

- the URDF's visual geometry of both sticks (platforms, horns, linkages, rods, socks), posed by
  Pinocchio with the loops closed; the base plate;
- the item with its shape and pose, and the support plane at ``support_height`` (and the walls
  of a container the item sits in, or the rails of a rack it rests on, the plane then their
  floor);
- each contact force as an arrow from its point of action, ``force_scale`` metres per newton
  (default 20 mm/N), red;
- each F/T sensor's six components as bars beside the sensor, each bar's length its share of
  the axis limit (+-25 N, +-125 mN m), inside a grey box marking the limit: forces blue,
  torques orange;
- the planned tip paths as lines (and, for an execution log, the executed ones in green).

meshcat is imported here only; nothing in ``hashi_plan`` imports this module.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hashi_plan.container import Container
from hashi_plan.rack import Rack
from hashi_plan.viz.frames import Frames

ROBOT_COLOR, SOCK_COLOR, ITEM_COLOR = 0x8C99A6, 0xF2F2F2, 0xE8A33D
SUPPORT_COLOR, FORCE_COLOR = 0xC8C8C8, 0xD62728
GAUGE_COLORS = (0x1F77B4, 0xFF7F0E)  # force, torque
TRAIL_COLORS = (0x555555, 0x2CA02C)  # planned, executed
#: Rotations taking meshcat's cylinder axis (Y) onto x, y and z.
_Y_TO = (
    np.array([[0.0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),  # Rz(-90 deg)
    np.eye(4),
    np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]),  # Rx(+90 deg)
)
GAUGE_LENGTH, GAUGE_WIDTH = 0.03, 0.003  # a full-limit bar [m]


def draw_frames(
    vis, frames: Frames, *, force_scale: float = 0.02, play: bool = True, still: int = 0
) -> None:
    """Draw ``frames`` into the meshcat ``vis`` (a ``meshcat.Visualizer``) and animate it.

    Args:
        vis: the viewer; everything goes under ``vis["hashi"]``.
        frames: the playback.
        force_scale: arrow length per newton of contact force [m/N].
        play: start the animation at once (else frame ``still`` shows until played).
        still: the frame the static scene shows.
    """
    import meshcat.geometry as mg
    from meshcat.animation import Animation

    root = vis["hashi"]
    root.delete()
    robot = root["robot"]
    for name, (kind, size) in zip(frames.geometry_names, frames.geometry_shapes, strict=True):
        color = SOCK_COLOR if "tip" in name else ROBOT_COLOR
        shape = robot[name]["shape"]  # the animated node is its parent
        shape.set_object(_shape(mg, kind, size), mg.MeshLambertMaterial(color=color))
        if kind == "cylinder":  # meshcat's cylinders lie along their Y axis, the URDF's along Z
            shape.set_transform(_Y_TO[2])
    item = frames.plan.item
    geometry, fixed = _item_shape(mg, item["shape"], item["dimensions"], item.get("axis", "z"))
    root["item"]["shape"].set_object(geometry, mg.MeshLambertMaterial(color=ITEM_COLOR))
    root["item"]["shape"].set_transform(fixed)
    height = float(frames.plan.options.get("support_height", 0.0))
    limits = frames.plan.limits
    boxes = []  # a container's walls or a rack's rails, and the rack's floor under the support
    if "container" in limits:
        boxes = list(Container.from_record(limits["container"]).walls(limits["support_height"]))
    if "rack" in limits:
        rack = Rack.from_record(limits["rack"])
        boxes = list(rack.rails(limits["support_height"]))
        height = rack.floor(limits["support_height"])
    root["support"].set_object(
        mg.Box([0.3, 0.3, 0.004]), mg.MeshLambertMaterial(color=SUPPORT_COLOR, opacity=0.6)
    )
    root["support"].set_transform(_translation([0.0, 0.0, height - 0.002]))
    for i, (centre, half) in enumerate(boxes):
        fixture = root[f"fixture/{i}"]
        fixture.set_object(
            mg.Box((2.0 * half).tolist()),
            mg.MeshLambertMaterial(color=SUPPORT_COLOR, opacity=0.5, transparent=True),
        )
        fixture.set_transform(_translation(centre))
    for k in (0, 1):
        arrow = root[f"force/{k}"]
        arrow["shaft"].set_object(
            mg.Cylinder(1.0, 0.0012), mg.MeshLambertMaterial(color=FORCE_COLOR)
        )
        for axis in range(6):
            gauge = root[f"gauge/{k}/{axis}"]
            gauge["limit"].set_object(
                mg.Box([GAUGE_WIDTH, GAUGE_WIDTH, GAUGE_LENGTH]),
                mg.MeshLambertMaterial(color=0x999999, opacity=0.25, transparent=True),
            )
            gauge["bar"].set_object(
                mg.Box([GAUGE_WIDTH, GAUGE_WIDTH, 1.0]),
                mg.MeshLambertMaterial(color=GAUGE_COLORS[axis // 3]),
            )
        _line(mg, root[f"trail/planned/{k}"], frames.tip_trail[:, k], TRAIL_COLORS[0])
        if frames.executed_trail is not None:
            _line(mg, root[f"trail/executed/{k}"], frames.executed_trail[:, k], TRAIL_COLORS[1])

    limits = frames.plan.limits
    scale = np.r_[np.full(3, limits["sensor_force"]), np.full(3, limits["sensor_torque"])]
    # The static scene is frame ``still`` (what a paused or non-animating viewer shows) ...
    _pose(root, frames, still, force_scale, scale, animated=False)
    # ... and the animation every frame.
    animation = Animation(default_framerate=frames.fps)
    for i in range(len(frames.t)):
        with animation.at_frame(vis, i) as frame:
            _pose(frame["hashi"], frames, i, force_scale, scale, animated=True)
    vis.set_animation(animation, play=play, repetitions=1)


def _pose(node, frames: Frames, i: int, force_scale: float, scale, animated: bool) -> None:
    """Pose every moving object of frame ``i`` under ``node`` (a viewer node, or an animation
    frame's). meshcat animates positions, orientations and (as a property) scales, not
    matrices, so there each stretched object gets a rigid transform and a scale; a static
    node takes the scaled matrix."""

    def place(target, rigid, stretch) -> None:
        if animated:
            target.set_transform(rigid)
            target.set_property("scale", "vector3", list(stretch))
        else:
            target.set_transform(rigid @ np.diag([*stretch, 1.0]))

    for g, name in enumerate(frames.geometry_names):
        node["robot"][name].set_transform(frames.geometry_in_world[i, g])
    node["item"].set_transform(frames.item_in_world[i])
    for k in (0, 1):
        shaft = node[f"force/{k}/shaft"]
        pose, length = _arrow(frames.contact_point[i, k], frames.contact_force[i, k], force_scale)
        place(shaft, pose, (1.0, max(length, 1e-6), 1.0))
        share = np.abs(frames.sensor_wrench[i, k]) / scale
        for axis in range(6):
            origin = _gauge_origin(frames, i, k, axis)
            node[f"gauge/{k}/{axis}/limit"].set_transform(_translation(origin))
            bar = node[f"gauge/{k}/{axis}/bar"]
            bottom = origin - [0.0, 0.0, GAUGE_LENGTH / 2]
            height = max(float(share[axis]), 1e-6) * GAUGE_LENGTH
            place(bar, _translation(bottom + [0.0, 0.0, height / 2]), (1.0, 1.0, height))


def _shape(mg, kind: str, size: tuple[float, ...]):
    if kind == "box":
        return mg.Box(list(size))
    if kind == "cylinder":
        radius, length = size
        return mg.Cylinder(length, radius)
    return mg.Sphere(size[0])


def _item_shape(mg, shape: str, dimensions, axis_name: str):
    """The item's meshcat geometry and the fixed transform from its frame to the geometry's."""
    half = np.asarray(dimensions, dtype=float) / 2.0
    if shape == "box":
        return mg.Box(list(2 * half)), np.eye(4)
    if shape in ("ellipsoid", "sphere"):
        return mg.Ellipsoid(list(half)), np.eye(4)
    # cylinder and capsule (meshcat has no capsule: drawn as its bounding cylinder) about the
    # item's axis
    axis = "xyz".index(axis_name)
    radius = float(np.delete(half, axis).max())
    return mg.Cylinder(2 * half[axis], radius), _Y_TO[axis]


def _line(mg, node, points: NDArray, color: int) -> None:
    node.set_object(
        mg.Line(
            mg.PointsGeometry(np.asarray(points, dtype=np.float32).T),
            mg.LineBasicMaterial(color=color),
        )
    )


def _translation(position) -> NDArray[np.float64]:
    transform = np.eye(4)
    transform[:3, 3] = position
    return transform


def _arrow(point, force, scale: float) -> tuple[NDArray[np.float64], float]:
    """Rigid pose of a unit shaft along ``force`` ending at ``point``, and its length [m].

    meshcat's cylinder is centred on its Y axis; the pose puts Y along the force and the centre
    half the length before the point, so the arrow pushes on the item.
    """
    size = float(np.linalg.norm(force))
    if size < 1e-9:
        return _translation(point), 0.0
    direction = np.asarray(force) / size
    helper = np.array([1.0, 0, 0]) if abs(direction[0]) < 0.9 else np.array([0, 0, 1.0])
    x = np.cross(direction, helper)
    x /= np.linalg.norm(x)
    transform = np.eye(4)
    transform[:3, 0], transform[:3, 1], transform[:3, 2] = x, direction, np.cross(x, direction)
    length = size * scale
    transform[:3, 3] = np.asarray(point) - direction * length / 2.0
    return transform, length


def _gauge_origin(frames: Frames, i: int, k: int, axis: int) -> NDArray[np.float64]:
    """Six bars in a row beside sensor ``k``, outward from the gripper's centre line."""
    origin = frames.sensor_origin[i, k]
    centre = frames.sensor_origin[i].mean(axis=0)
    outward = origin - centre
    outward[2] = 0.0
    outward = outward / (np.linalg.norm(outward) or 1.0)
    return origin + outward * (0.012 + 0.005 * axis)
