"""The MuJoCo model: the URDF compiled through ``MjSpec``, loops as site ``connect`` equalities.

MuJoCo's URDF importer keeps every link as a body when the URDF's ``<mujoco><compiler>`` element
sets ``fusestatic="false"`` (the generator writes it), so each named frame of the URDF is a body
here. For each loop closure a site is added at the origin of both frame bodies and an equality of
type ``mjEQ_CONNECT`` with ``objtype = mjOBJ_SITE`` joins them. The site form is used on purpose:
the body form re-anchors the constraint at the model's reference configuration.

Geoms imported from the URDF's visuals are made non-colliding: contacts are modelled explicitly
by the planners, not by the robot's display geometry.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hashi_plan.errors import ConfigError
from hashi_plan.robot.loops import LoopClosure


def site_names(loop: LoopClosure) -> tuple[str, str]:
    """Names of the two MuJoCo sites of a loop closure."""
    return (f"{loop.name}_site1", f"{loop.name}_site2")


def build_mujoco_model(urdf: Path, loops: tuple[LoopClosure, ...]):
    """Compile the URDF into an ``mujoco.MjModel`` with the loop closures as equalities.

    Raises:
        ConfigError: a loop names a frame that MuJoCo did not keep as a body, or compilation
            fails.
    """
    spec = robot_spec(urdf, loops)
    try:
        return spec.compile()
    except ValueError as err:
        raise ConfigError(f"MuJoCo cannot compile {urdf}: {err}") from err


def robot_spec(urdf: Path, loops: tuple[LoopClosure, ...]):
    """The robot as an (uncompiled) ``mujoco.MjSpec``, loops added, for callers that add more
    (a simulation scene, actuators, sensors)."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(urdf))
    for geom in spec.geoms:
        geom.contype = 0
        geom.conaffinity = 0
    for loop in loops:
        sites = []
        for frame, site_name in zip((loop.frame1, loop.frame2), site_names(loop), strict=True):
            body = spec.body(frame)
            if body is None:
                raise ConfigError(f"loop {loop.name!r}: MuJoCo model has no body {frame!r}")
            site = body.add_site()
            site.name = site_name
            site.pos = np.zeros(3)
            sites.append(site_name)
        equality = spec.add_equality()
        equality.name = loop.name
        equality.type = mujoco.mjtEq.mjEQ_CONNECT
        equality.objtype = mujoco.mjtObj.mjOBJ_SITE
        equality.name1, equality.name2 = sites
        equality.data = np.zeros(equality.data.shape)  # the default anchor is not zero
    return spec
