"""Turn solved grasp states into a :class:`~hashi_plan.plan.Plan`: every quantity in the world
frame, with the geometry, item, limits and solver blocks a reader needs to re-check it."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.plan.schema import Plan
from hashi_plan.primitives.core.plan_record import hardware_limits, item_record, plan_geometry
from hashi_plan.primitives.core.plan_rows import stick_trajectory
from hashi_plan.primitives.core.scene import GRAVITY, Scene
from hashi_plan.primitives.grasp.knot import FORCE, STICK, SUPPORT, TORSION
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.grasp.parameters import grasp_shaft_heights, shelf_parameters
from hashi_plan.robot.model import Robot


def assemble_plan(
    robot: Robot, scene: Scene, options: GraspOptions, states: np.ndarray, solver: dict
) -> Plan:
    """Build the plan from the solved states ``(K, NX)``: every quantity in the world frame."""
    times = scene.times
    k_touch, item = scene.index("squeeze"), scene.item
    bases = scene.knot_bases
    # the gripper at every knot, stacked: rotation (K, 3, 3) and the rest (K, 3)
    rotation = np.array([b.rotation for b in bases])
    position = np.array([b.position for b in bases])
    velocity = np.array([b.velocity for b in bases])
    omega, alpha = np.array([b.omega for b in bases]), np.array([b.alpha for b in bases])
    com_g = scene.com_in_gripper
    # BaseState.point_acceleration at every knot: a + R (alpha x r + omega x (omega x r))
    com_acceleration = np.array([b.acceleration for b in bases]) + np.einsum(
        "kij,kj->ki", rotation, np.cross(alpha, com_g) + np.cross(omega, np.cross(omega, com_g))
    )
    # the item's apparent gravity in the gripper frame: R^T (g - a_com)
    gravity = np.einsum("kji,kj->ki", rotation, GRAVITY - com_acceleration)
    count = len(times)
    settle = shelf_settle(robot, scene, states)
    sticks = []
    for stick in (0, 1):
        contact = scene.contacts[stick]
        basis = np.column_stack([*contact.tangents, contact.normal])
        sticks.append(
            stick_trajectory(
                robot,
                stick,
                x=states[:, STICK[stick]],
                force=states[:, FORCE[stick]] @ basis.T,
                torsion=states[:, TORSION[stick]],
                normal=np.tile(contact.normal, (count, 1)),
                surface=contact.point + settle,
                gravity=gravity,
                base_position=position,
                base_rotation=rotation,
                contact_stiffness=item.contact_stiffness,
                active=np.arange(count) >= k_touch,  # touching from k_touch on
                along=contact.along,
            )
        )
    r_wi = rotation @ scene.item_rotation_in_gripper
    item_position = position + np.einsum("kij,kj->ki", rotation, com_g + settle)
    item_velocity = velocity + np.einsum("kij,kj->ki", rotation, np.cross(omega, com_g))
    item_acceleration = com_acceleration.copy()
    # Until the lift the item rests on the support, wherever the arm is (it lowers the
    # gripper into a container during the approach).
    resting = np.arange(count) < scene.index("lift")
    item_position[resting] = scene.com_world
    item_velocity[resting] = 0.0
    item_acceleration[resting] = 0.0
    return Plan(
        kind="grasp",
        t=times.copy(),
        phases=scene.phases,
        base_position=position,
        base_quaternion=Rotation.from_matrix(rotation).as_quat(scalar_first=True),
        object_position=item_position,
        object_quaternion=Rotation.from_matrix(r_wi).as_quat(scalar_first=True),
        object_velocity=item_velocity,
        object_acceleration=item_acceleration,
        object_angular_velocity=np.einsum("kij,kj->ki", rotation, omega),
        object_angular_acceleration=np.einsum("kij,kj->ki", rotation, alpha),
        support_force=states[:, SUPPORT].copy(),
        # the gripper moves while the item rests (into a container, along a rack): the rods'
        # load is the gripper's acceleration, which the item's no longer tells (as the rows
        # have it, that of the gripper's point at the item's centre)
        base_acceleration=com_acceleration if scene.arm_approaches else None,
        sticks=(sticks[0], sticks[1]),
        geometry=plan_geometry(robot),
        item=item_record(item),
        limits=plan_limits(robot, scene, options),
        solver=solver,
        options={k: v for k, v in asdict(options).items()},
    )


def shelf_settle(robot: Robot, scene: Scene, states: np.ndarray) -> np.ndarray:
    """How far the item has settled onto a shelf at each knot ``(K, 3)`` [m], gripper frame:
    by its dent and the rod's bending at the contact, ``-f_n (1/k_item + 1/k_rod(s)) n``
    (zero without a shelf, :func:`~hashi_plan.primitives.grasp.parameters.shelf_parameters`)."""
    if scene.contacts[0].along <= 0.0:
        return np.zeros((len(scene.times), 3))
    compliance = shelf_parameters(robot, scene)["shelf_compliance"]
    fn = states[:, FORCE[0]][:, 2]
    return -(fn * compliance)[:, None] * scene.contacts[0].normal


def plan_limits(robot: Robot, scene: Scene, options: GraspOptions) -> dict:
    """The ``limits`` block: every value the planner enforced; and the sensors' measuring
    ranges, beyond which their readings saturate (``sensor_*_range``)."""
    return {
        **hardware_limits(robot, options, options.sensor_limit),
        "friction_margin": options.friction_margin,
        "damage_force": scene.item.damage_force,
        "support_height": scene.support_height,
        "support_clearance": options.support_clearance,
        # the least normal force at each contact while the item is off the support [N]
        "min_squeeze": options.min_squeeze,
        # the grasp's (and its reversal's) shaft points, above the tip centre on the rod [m]
        "grasp_shaft_heights": list(grasp_shaft_heights(robot, scene)),
        # the walls and rim the sticks kept clear of until the transport, if any
        **({} if scene.container is None else {"container": scene.container.record()}),
        # the rack the item rested on, whose slot and floor the sticks kept in and over
        **({} if scene.rack is None else {"rack": scene.rack.record()}),
        # stick 0's contact on its shaft, this far up from the tip, its rod along the item's
        # face from the tip to the item's near side [m]
        **({} if scene.contacts[0].along <= 0.0 else {"shelf": shelf_record(robot, scene)}),
    }


def shelf_record(robot: Robot, scene: Scene) -> dict:
    """The plan file's ``limits.shelf``: which stick carries the item on its shaft, how far up
    the rod from the tip the contact lies and how far the item reaches up it [m]."""
    values = shelf_parameters(robot, scene)
    return {"stick": 0, "along": values["shelf_along"], "near": values["shelf_near"]}
