"""The grasp's numbers: the parameter values of one grasp and each knot's motion, for the
problem built once per structure (:mod:`hashi_plan.primitives.grasp.knot` lays them out).
"""

from __future__ import annotations

import numpy as np

from hashi_plan.primitives.core.scene import GRAVITY, Scene
from hashi_plan.primitives.core.shelf import shelf_compliance
from hashi_plan.primitives.grasp.fixtures import (
    container_parameters,
    floor_height,
    rack_parameters,
)
from hashi_plan.primitives.grasp.knot import NX, SHAFT_POINTS, WEIGHTS, knot_data
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.robot.geometry import rod_bend_profile, rod_length, tip_bending_stiffness
from hashi_plan.robot.limits import sensor_bounds, usable_limits
from hashi_plan.robot.model import Robot


def grasp_parameters(
    robot: Robot,
    scene: Scene,
    options: GraspOptions,
    guess: np.ndarray,
    end_load: tuple[float, float] | None,
) -> dict:
    """The values of :data:`~hashi_plan.primitives.grasp.knot.PARAMETERS` for a grasp in
    ``scene``."""
    item, g = scene.item, robot.geometry
    s = options.friction_margin
    usable = usable_limits(robot, options)
    k_rod = tip_bending_stiffness(g)
    rod = rod_length(g)
    shaft_heights = grasp_shaft_heights(robot, scene)
    # At the start nothing touches the item: the support carries its weight.
    resting = -item.mass * GRAVITY
    line = grasp_line(scene)  # unit, gripper frame: from stick 0's contact to stick 1's
    force_bound, torque_bound = sensor_bounds(robot, options.sensor_limit)
    values = {
        "start": np.concatenate([guess[0], np.zeros(NX - 9), resting]),
        "resting": resting,
        "end_load": (0.0, 0.0) if end_load is None else end_load,
        "line": line,
        "half_width": extent_along_line(scene, line),
        "com": scene.com_in_gripper,
        "shaft_distance": shaft_heights,
        "shaft_profile": [rod_bend_profile(d, rod) for d in shaft_heights],
        "mu": item.friction / s,
        "mu_t": item.torsional_friction / s,
        "mu_s": item.support_friction / s,
        # series compliance of a contact [m/N]: the item's dent and the rod bending at the tip
        "compliance": 1.0 / item.contact_stiffness + 1.0 / k_rod,
        "contact_stiffness": item.contact_stiffness,
        "rod_stiffness": k_rod,
        "lowest_tip": floor_height(scene) + g.sock_radius + options.support_clearance,
        "min_squeeze": options.min_squeeze,
        "damage_force": item.damage_force,
        "sensor_force_bound": force_bound,
        "sensor_torque_bound": torque_bound,
        "sock_radius": g.sock_radius,
        "stick_radius": g.stick_radius,
        "item_height": float(item.dimensions[2]),
        "mass": item.mass,
        **container_parameters(scene, g.stick_length),
        **rack_parameters(scene),
        **shelf_parameters(robot, scene),
        **usable,
        **{f"w_{name}": options.weights[name] for name in WEIGHTS},
    }
    for stick, contact in enumerate(scene.contacts):
        values[f"point{stick}"] = contact.point
        values[f"basis{stick}"] = np.column_stack([*contact.tangents, contact.normal])
        values[f"touch{stick}"] = contact.touch
        values[f"pre{stick}"] = contact.pre
    return values


def shelf_parameters(robot: Robot, scene: Scene) -> dict:
    """A shelf's parameters (:func:`~hashi_plan.primitives.grasp.knot.shelf_rows`; unused,
    and zero or the sock's, without one): the contact's distance up the rod [m], its series
    compliance (the item's dent and the rod's bending there) [m/N], the item's extent from
    its centre toward the tips and the tip's distance up the rod to the item's near side [m].
    """
    along = scene.contacts[0].along
    r_ig = scene.item_rotation_in_gripper.T
    up_the_sticks = np.array([0.0, 0.0, 1.0])  # G's z: pivot to tip
    reach = scene.item.support(r_ig @ up_the_sticks)
    back = scene.item.support(r_ig @ -up_the_sticks)
    return {
        "shelf_along": along,
        "shelf_compliance": shelf_compliance(robot.geometry, scene.item, along),
        "shelf_reach": reach,
        "shelf_near": along + back if along > 0.0 else 0.0,
        "shelf_base_z": scene.base(scene.take_up_start or 0.0).position[2],
    }


def grasp_knot_data(scene: Scene) -> np.ndarray:
    """Each knot's motion and interval ``(N_DATA, K)`` (:func:`knot_data`)."""
    inertia_g = (
        scene.item_rotation_in_gripper
        @ np.diag(scene.item.inertia)
        @ scene.item_rotation_in_gripper.T
    )
    times = scene.times
    # Quadrature weight of each knot's running cost: half of each adjacent interval.
    weight_dt = 0.5 * (np.diff(times, prepend=times[0]) + np.diff(times, append=times[-1]))
    intervals = np.append(np.diff(times), 0.0)
    columns = []
    k_lift = scene.index("lift")
    for k, base in enumerate(scene.knot_bases):
        g_eff = base.rotation.T @ (GRAVITY - base.point_acceleration(scene.com_in_gripper))
        euler = inertia_g @ base.alpha + np.cross(base.omega, inertia_g @ base.omega)
        # until the lift the item rests, whatever the arm does (a shelf's take-up raises it)
        item_g = base.rotation.T @ GRAVITY if k < k_lift else g_eff
        columns.append(
            knot_data(
                base.rotation, g_eff, euler, base.position[2], weight_dt[k], intervals[k], item_g
            )
        )
    return np.column_stack(columns)


def grasp_line(scene: Scene) -> np.ndarray:
    """Unit direction from stick 0's contact to stick 1's, horizontal, gripper frame."""
    line = scene.contacts[1].point - scene.contacts[0].point
    line[2] = 0.0
    return line / np.linalg.norm(line)


def extent_along_line(scene: Scene, line: np.ndarray) -> tuple[float, float]:
    """How far the item reaches from its centre toward stick 0 (``-line``) and stick 1
    (``+line``) [m]."""
    r_ig = scene.item_rotation_in_gripper.T
    return (scene.item.support(r_ig @ -line), scene.item.support(r_ig @ line))


def grasp_shaft_heights(robot: Robot, scene: Scene) -> tuple[float, ...]:
    """Where the grasp keeps the shafts outside the item [m above the tip centre, on the rod's
    axis]: three points from the sock's top to the item's top (above the grasp line) plus a
    sock radius."""
    r = robot.geometry.sock_radius
    top = _item_top_above_contacts(scene)
    return tuple(float(d) for d in np.linspace(r, top + r, SHAFT_POINTS))


def _item_top_above_contacts(scene: Scene) -> float:
    """How far the item reaches up the sticks past the grasp line [m] (G's z points down, along
    the sticks): the top of an upright item under level sticks, the far side of one held
    across tilted sticks."""
    contact_above_com = scene.com_in_gripper[2] - scene.contacts[0].point[2]
    up_the_sticks = scene.item_rotation_in_gripper.T @ np.array([0.0, 0.0, -1.0])
    return float(scene.item.support(up_the_sticks) - contact_above_com)
