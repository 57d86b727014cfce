"""Play a plan or an execution log: in a live meshcat viewer, or as a static HTML file.

Both start meshcat's own server on localhost (it keeps the scene; nothing leaves the machine).
The static file is the server's snapshot of the scene with the viewer's JavaScript inlined, so it
opens in a browser with no server running.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

from hashi_plan._io import atomic_write_text
from hashi_plan.errors import ConfigError
from hashi_plan.robot.model import Robot
from hashi_plan.viz.frames import Frames, frames_from_log, frames_from_plan

#: Where the default camera looks from and at, in the world [m] (the grasp region).
CAMERA_POSITION, CAMERA_TARGET = (0.26, -0.32, 0.26), (0.0, 0.0, 0.12)


def load_plan_or_log(path: str | Path):
    """``(plan, log)`` from a plan file (``hashi-plan/1``; ``log`` is ``None``) or an execution
    log (``hashi-log/1``; ``plan`` is the one it ran).

    Raises:
        ConfigError: neither, or invalid.
    """
    from hashi_plan.execute.log import SCHEMA as LOG_SCHEMA
    from hashi_plan.execute.log import load_log
    from hashi_plan.plan.schema import SCHEMA as PLAN_SCHEMA
    from hashi_plan.plan.schema import load_plan

    try:
        schema = json.loads(Path(path).read_text(encoding="utf-8")).get("schema")
    except (OSError, json.JSONDecodeError, AttributeError) as err:
        raise ConfigError(f"cannot read {path} as a plan or an execution log: {err}") from err
    if schema == PLAN_SCHEMA:
        return load_plan(path), None
    if schema == LOG_SCHEMA:
        log = load_log(path)
        return log.plan, log
    raise ConfigError(
        f"{path}: schema {schema!r} is neither {PLAN_SCHEMA!r} (a plan) nor {LOG_SCHEMA!r} (a log)"
    )


def load_frames(robot: Robot, path: str | Path, fps: float = 30.0) -> Frames:
    """Frames of a plan file or an execution log (see :func:`load_plan_or_log`)."""
    plan, log = load_plan_or_log(path)
    return frames_from_plan(robot, plan, fps) if log is None else frames_from_log(robot, log, fps)


def open_viewer():
    """A meshcat viewer with its server started on localhost, the camera on the grasp."""
    import meshcat

    vis = meshcat.Visualizer()
    set_camera(vis)
    vis["/Grid"].set_property("visible", False)  # the support plane is drawn instead
    return vis


def set_camera(vis, position=CAMERA_POSITION, target=CAMERA_TARGET) -> None:
    """Look at ``target`` from ``position`` (world, z up) [m]."""
    import numpy as np

    target_transform = np.eye(4)
    target_transform[:3, 3] = target
    vis["/Cameras/default"].set_transform(target_transform)
    # The camera's own node is y-up: world (x, y, z) is (x, z, -y) there.
    offset = np.subtract(position, target)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )


def play(frames: Frames, *, force_scale: float = 0.02, autoplay: bool = True, still: int = 0):
    """Draw and animate ``frames`` in a new viewer; returns it (``vis.url()`` is its page)."""
    from hashi_plan.viz.meshcat_view import draw_frames

    vis = open_viewer()
    draw_frames(vis, frames, force_scale=force_scale, play=autoplay, still=still)
    return vis


def write_html(
    frames: Frames,
    path: str | Path,
    *,
    force_scale: float = 0.02,
    autoplay: bool = True,
    still: int = 0,
) -> Path:
    """Write the animated playback as one self-contained HTML file, atomically (``autoplay``:
    start the animation on opening; else frame ``still`` shows until played)."""
    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its (unused) server URL
        vis = play(frames, force_scale=force_scale, autoplay=autoplay, still=still)
    try:
        html = vis.static_html()
    finally:
        _stop_server(vis)
    return atomic_write_text(path, html)


def _stop_server(vis) -> None:
    """meshcat keeps its server process until the viewer is collected; stop it now."""
    process = getattr(vis.window, "server_proc", None)
    if process is not None:
        process.kill()
        process.wait()
