"""The MuJoCo scene in which plans are verified.

Built from the robot's loop-closed MuJoCo spec (the same URDF and site ``connect`` equalities as
:func:`hashi_plan.load_robot`), plus:

- the gripper base welded to a mocap "arm" body moved along the plan's base trajectory;
- each tip's sock as a collision sphere, and the item as a free body with its shape, mass,
  friction and torsional friction (``condim = 4``, elliptic cones); the support as a plane;
  contact pairs take the sock's or the support's friction (geom priority);
- the six servos as position actuators with the XC330 stall torques (the leadscrew force for
  the platforms); their goal positions are rate-limited to the servo speeds by the simulator;
- a force and a torque sensor at each stick's F/T sensor frame;
- for a plan in a container (``limits.container``), its four walls on a fixed body, which the
  socks, the item and every part of the sticks (rods, platforms, horns, linkages) collide with,
  so that a plan clipping one is disturbed as a real one would be (and a run in which a stick
  touches one fails its verdict); for a plan on a rack (``limits.rack``), likewise its two
  rails, the item resting on their tops, the support plane moved down to the floor beneath.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from hashi_plan.container import Container
from hashi_plan.errors import ConfigError
from hashi_plan.plan.check_shelf import shaft_stiffness
from hashi_plan.plan.phases import phase_mask
from hashi_plan.plan.schema import Plan
from hashi_plan.rack import Rack
from hashi_plan.robot.configuration import actuated_configuration, close_loops, joint_index
from hashi_plan.robot.model import ACTUATED, Robot
from hashi_plan.robot.mujoco_model import robot_spec

#: Contact impedance of the sock and support contacts: near rigid, so the contact's compliance
#: is the sock's spring alone (MuJoCo's soft contact would add its own, mass-dependent one).
STIFF_CONTACT = (0.99, 0.9999, 0.0005, 0.5, 2.0)


@dataclass(frozen=True)
class ServoModel:
    """Position-servo and mechanism parameters of the simulation.

    Attributes:
        horn_kp: horn position gain [N m/rad]; horn_kv: damping [N m s/rad].
        platform_kp: platform position gain [N/m]; platform_kv: [N s/m].
        horn_armature: reflected rotor inertia of a horn servo [kg m^2] (assumption: a rotor of
            about 6e-9 kg m^2 through the 288:1 gearbox; it also keeps ``kp`` stable at the step).
        platform_armature: reflected inertia of a platform drive [kg].
        passive_damping: damping of the passive pivot and ball joints [N m s/rad].
        passive_armature: armature of the passive joints [kg m^2] (numerical regularisation).
        sock_mass: mass of each compliant sock [kg].
        contact_timeconst: MuJoCo ``solref`` time constant of the sock and support contacts [s]
            (stiff: the item's compliance is the sock's spring).
        base_mass: mass of the base plate welded to the arm [kg].
        impratio: MuJoCo's frictional-to-normal impedance ratio (elliptic cones).
        noslip_iterations: iterations of MuJoCo's no-slip post-solver, which removes the creep
            of its soft friction inside the friction cone (what a grasp needs).
        timestep: simulation step [s].
    """

    horn_kp: float = 200.0
    horn_kv: float = 0.6
    platform_kp: float = 2.0e4
    platform_kv: float = 50.0
    horn_armature: float = 5e-4
    platform_armature: float = 0.05
    passive_damping: float = 1e-5
    passive_armature: float = 1e-8
    sock_mass: float = 2e-4
    contact_timeconst: float = 0.002
    base_mass: float = 0.05
    impratio: float = 100.0
    noslip_iterations: int = 20
    timestep: float = 5e-4


#: The touch sensor's sphere around each sock, in sock radii: a contact of the sock lies
#: on its surface, so a little more than one takes each in.
TOUCH_REACH = 1.1


@dataclass(frozen=True)
class VerificationScene:
    """A compiled scene and the names to address it by (``touch``: each stick's touch
    sensor, the normal force of its contacts with the item: its sock's, or a lift's shelf's
    on the stick that carries the item on its shaft)."""

    model: object
    actuators: tuple[tuple[str, str, str], tuple[str, str, str]]
    sensors: tuple[tuple[str, str], tuple[str, str]]
    item_body: str
    touch: tuple[str, str] = ("s0_touch", "s1_touch")
    fixtures: tuple[str, ...] = ()


def build_scene(robot: Robot, plan: Plan, servo: ServoModel) -> VerificationScene:
    """Compile the verification scene for ``plan``.

    Raises:
        ConfigError: the plan's item has an unknown shape, or MuJoCo cannot compile the scene.
    """
    import mujoco

    g, item = robot.geometry, plan.item
    spec = robot_spec(robot.urdf_path, robot.loops)
    spec.option.timestep = servo.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # MuJoCo's friction is soft: at the default impratio of 1 a held item creeps out of a grip
    # that is inside its friction cone. A high impratio makes friction as stiff as the normal.
    spec.option.impratio = servo.impratio
    spec.option.noslip_iterations = servo.noslip_iterations
    spec.option.gravity = np.asarray(plan.limits["gravity"])
    # The arm: a mocap body on the plan's base trajectory, with the gripper welded to it. (A
    # mocap gripper would be teleported with zero velocity, and friction, which acts on
    # velocities, would never see the sticks lift.)
    base = spec.body("base_link")
    base.pos = plan.base_position[0]
    base.quat = plan.base_quaternion[0]
    free = base.add_freejoint()
    free.name = "base_free"
    base.mass = servo.base_mass  # the base plate: moving now, so it needs mass
    base.inertia = [servo.base_mass * 0.05**2 / 6] * 3
    base.explicitinertial = True
    arm = spec.worldbody.add_body()
    arm.name = "arm"
    arm.mocap = True
    arm.pos = plan.base_position[0]
    arm.quat = plan.base_quaternion[0]
    for body, name in ((arm, "arm_site"), (base, "base_site")):
        site = body.add_site()
        site.name = name
    weld = spec.add_equality()
    weld.name = "arm_weld"
    weld.type = mujoco.mjtEq.mjEQ_WELD
    weld.objtype = mujoco.mjtObj.mjOBJ_SITE
    weld.name1, weld.name2 = "arm_site", "base_site"
    weld.data = np.zeros(weld.data.shape)
    weld.data[10] = 1.0  # torque scale of the weld (MuJoCo's default is 1)

    for equality in spec.equalities:
        # The loops and the arm weld: rigid, as the real linkages are. A soft constraint's
        # force per unit violation scales with the light linkage's effective mass, so its
        # impedance is set near 1 (force ~ d / (1 - d)) to keep the stretch at micrometres.
        equality.solref = [servo.contact_timeconst, 1.0]
        equality.solimp = [0.9999, 0.9999, 0.001, 0.5, 2.0]
    for joint in spec.joints:
        if any(joint.name.endswith(name) for name in ACTUATED):
            joint.armature = (
                servo.platform_armature if "platform" in joint.name else servo.horn_armature
            )
        else:
            joint.damping = [servo.passive_damping, 0.0, 0.0]
            joint.armature = servo.passive_armature

    sock_friction = [item["friction"], item["torsional_friction"], 1e-5]
    # the item's dent and the rod's bending in series, as the planner models the contact
    k = 1.0 / (1.0 / item["contact_stiffness"] + 1.0 / plan.geometry["tip_stiffness"])
    sock_mass = servo.sock_mass
    for stick in (0, 1):
        # The contact compliance, as the planner models it: the sock hangs from the tip on
        # three slide joints with the contact's series stiffness (critically damped), and
        # touches the item through a stiff contact.
        sock_body = spec.body(f"s{stick}_tip").add_body()
        sock_body.name = f"s{stick}_sock_body"
        sock_body.mass = sock_mass
        sock_body.inertia = [0.4 * sock_mass * g.sock_radius**2] * 3
        sock_body.explicitinertial = True
        # One slide joint along the planned contact normal (in the tip's frame at the touch):
        # the planner's compliance is normal only; tangential springs would let the sock ride
        # up the item instead of lifting it.
        _add_spring(sock_body, f"s{stick}_sock", _normal_in_tip_frame(plan, stick), k)
        if phase_mask(plan.phases, "rolling").any():
            # Rolling sweeps the contact around the sock in the plane across the roll axis;
            # a second spring in that plane keeps the compliance along the contact normal.
            axis = _across_in_tip_frame(plan, stick)
            _add_spring(sock_body, f"s{stick}_sock_across", axis, k)
        sock = sock_body.add_geom()
        sock.name = f"s{stick}_sock"
        sock.solref = [servo.contact_timeconst, 1.0]
        sock.solimp = list(STIFF_CONTACT)
        sock.type = mujoco.mjtGeom.mjGEOM_SPHERE
        sock.size = [g.sock_radius, 0.0, 0.0]
        sock.contype, sock.conaffinity, sock.condim = 1, 1, 4
        sock.friction = sock_friction
        sock.priority = 2
        sock.mass = 0.0
        sock.density = 0.0
        # a touch sensor over the sock: the normal force of its contacts (the squeeze the
        # item feels), which no real sensor reads; the trials judge damage by it
        touch_site = sock_body.add_site()
        touch_site.name = f"s{stick}_touch_site"
        touch_site.type = mujoco.mjtGeom.mjGEOM_SPHERE
        touch_site.size = [TOUCH_REACH * g.sock_radius, 0.0, 0.0]
        touch = spec.add_sensor()
        touch.name = f"s{stick}_touch"
        touch.type = mujoco.mjtSensor.mjSENS_TOUCH
        touch.objtype = mujoco.mjtObj.mjOBJ_SITE
        touch.objname = touch_site.name
        site = spec.body(f"s{stick}_ft_sensor").add_site()
        site.name = f"s{stick}_ft_site"
        for kind, suffix in (
            (mujoco.mjtSensor.mjSENS_FORCE, "force"),
            (mujoco.mjtSensor.mjSENS_TORQUE, "torque"),
        ):
            sensor = spec.add_sensor()
            sensor.name = f"s{stick}_ft_{suffix}"
            sensor.type = kind
            sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
            sensor.objname = site.name

    touch = ["s0_touch", "s1_touch"]
    if "shelf" in plan.limits:
        _add_shelf(spec, plan, servo, k_item=item["contact_stiffness"], friction=sock_friction)
        touch[int(plan.limits["shelf"]["stick"])] = f"s{plan.limits['shelf']['stick']}_shelf_touch"

    floor = spec.worldbody.add_geom()
    floor.name = "support"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [1.0, 1.0, 0.01]
    floor.pos = [0.0, 0.0, _floor_height(plan.limits)]
    floor.friction = [item["support_friction"], item["torsional_friction"], 1e-5]
    floor.priority = 2
    floor.condim = 4
    floor.solref = [servo.contact_timeconst, 1.0]
    floor.solimp = list(STIFF_CONTACT)

    fixtures = _add_fixtures(spec, plan.limits)

    body = spec.worldbody.add_body()
    body.name = "item"
    body.pos = plan.object_position[0]
    body.quat = plan.object_quaternion[0]
    body.add_freejoint().name = "item_free"
    geom = body.add_geom()
    geom.name = "item_geom"
    _shape(geom, item)
    geom.mass = item["mass"]
    geom.condim = 4
    geom.friction = [item["friction"], item["torsional_friction"], 1e-5]

    actuators = []
    for stick in (0, 1):
        names = []
        for joint_name in ACTUATED:
            joint = f"s{stick}_{joint_name}"
            actuator = spec.add_actuator()
            actuator.name = f"{joint}_servo"
            actuator.target = joint
            actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
            platform = joint_name == "platform"
            kp = servo.platform_kp if platform else servo.horn_kp
            kv = servo.platform_kv if platform else servo.horn_kv
            actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            actuator.gainprm = [kp] + [0.0] * 9
            actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            actuator.biasprm = [0.0, -kp, -kv] + [0.0] * 7
            limit = g.platform_force if platform else g.horn_servo_torque
            actuator.forcelimited = True
            actuator.forcerange = [-limit, limit]
            names.append(actuator.name)
        actuators.append(tuple(names))
    try:
        model = spec.compile()
    except ValueError as err:
        raise ConfigError(f"MuJoCo cannot compile the verification scene: {err}") from err
    sensors = tuple((f"s{k}_ft_force", f"s{k}_ft_torque") for k in (0, 1))
    return VerificationScene(
        model,
        (actuators[0], actuators[1]),
        (sensors[0], sensors[1]),
        "item",
        touch=(touch[0], touch[1]),
        fixtures=fixtures,
    )


def _add_shelf(spec, plan: Plan, servo: ServoModel, *, k_item: float, friction: list) -> None:
    """A shelf's shaft, the part of the rod the item rests on: a capsule from the sock up the
    rod to the item's near side, on a body of its own hanging from the tip on a slide joint
    along the contact normal, with the contact's series stiffness (the item's dent and the
    rod's bending at the contact, as the planner models it); it touches the item (and the
    fixtures) through a stiff contact, as the sock does. The rest of the rod stays out of
    the item's contact, as it is everywhere else."""
    import mujoco

    geo, shelf = plan.geometry, plan.limits["shelf"]
    stick, along, near = int(shelf["stick"]), float(shelf["along"]), float(shelf["near"])
    k_rod = shaft_stiffness(geo, along)
    body = spec.body(f"s{stick}_tip").add_body()
    body.name = f"s{stick}_shelf_body"
    body.mass = servo.sock_mass
    body.inertia = [0.4 * servo.sock_mass * geo["sock_radius"] ** 2] * 3
    body.explicitinertial = True
    stiffness = 1.0 / (1.0 / k_item + 1.0 / k_rod)
    _add_spring(body, f"s{stick}_shelf", _normal_in_tip_frame(plan, stick), stiffness)
    # the tip frame has the sensor frame's orientation, whose z runs along the rod to the tip
    shaft = body.add_geom()
    shaft.name = f"s{stick}_shelf"
    shaft.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    shaft.fromto = [0.0, 0.0, -geo["sock_radius"], 0.0, 0.0, -near]
    shaft.size = [geo["stick_radius"], 0.0, 0.0]
    shaft.contype, shaft.conaffinity, shaft.condim = 1, 1, 4
    shaft.friction = friction
    shaft.priority = 2
    shaft.solref = [servo.contact_timeconst, 1.0]
    shaft.solimp = list(STIFF_CONTACT)
    shaft.mass = 0.0
    shaft.density = 0.0
    # a touch sensor over the shaft: the normal force the item rests on it with (the trials
    # judge damage by it); the shelf's sock past the item carries nothing
    site = body.add_site()
    site.name = f"s{stick}_shelf_touch_site"
    site.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    site.fromto = shaft.fromto
    site.size = [TOUCH_REACH * geo["stick_radius"], 0.0, 0.0]
    sensor = spec.add_sensor()
    sensor.name = f"s{stick}_shelf_touch"
    sensor.type = mujoco.mjtSensor.mjSENS_TOUCH
    sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
    sensor.objname = site.name
    # the shelf and the sock are two bodies on the tip, which MuJoCo would let collide
    exclude = spec.add_exclude()
    exclude.bodyname1, exclude.bodyname2 = body.name, f"s{stick}_sock_body"


def _add_fixtures(spec, limits: dict) -> tuple[str, ...]:
    """A plan's container walls or rack rails as boxes on a fixed body (see
    :func:`_add_fixture`). Returns the boxes' geom names."""
    support = limits["support_height"]
    if "container" in limits:
        walls = Container.from_record(limits["container"]).walls(support)
        return _add_fixture(spec, "container", walls)
    if "rack" in limits:
        return _add_fixture(spec, "rack", Rack.from_record(limits["rack"]).rails(support))
    return ()


def _add_fixture(spec, name: str, boxes) -> tuple[str, ...]:
    """Boxes ``(centre, half size)`` on a fixed body, colliding with the socks, the item and
    every part of the sticks (given a collision class of their own, ``contype`` 2, that touches
    nothing else). Returns their geom names."""
    import mujoco

    for geom in spec.geoms:
        if geom.contype == 0 and geom.conaffinity == 0:  # the robot's own, kept out of contact
            geom.contype = 2
    body = spec.worldbody.add_body()
    body.name = name
    names = []
    for i, (centre, size) in enumerate(boxes):
        box = body.add_geom()
        box.name = f"{name}_box{i}"
        box.type = mujoco.mjtGeom.mjGEOM_BOX
        box.pos, box.size = centre.tolist(), size.tolist()
        box.contype, box.conaffinity = 1, 3
        names.append(box.name)
    return tuple(names)


def _floor_height(limits: dict) -> float:
    """The plane under everything: the support, or a rack's floor beneath its rails [m]."""
    if "rack" in limits:
        return Rack.from_record(limits["rack"]).floor(limits["support_height"])
    return limits["support_height"]


def _add_spring(body, name: str, axis: np.ndarray, stiffness: float) -> None:
    """A slide joint of ``body`` along ``axis`` with ``stiffness`` [N/m], critically damped for
    the body's mass."""
    import mujoco

    joint = body.add_joint()
    joint.name = name
    joint.type = mujoco.mjtJoint.mjJNT_SLIDE
    joint.axis = axis
    joint.stiffness = [stiffness, 0.0, 0.0]
    joint.damping = [2.0 * np.sqrt(stiffness * body.mass), 0.0, 0.0]


def _touch_in_tip_frame(plan: Plan, stick: int) -> tuple[np.ndarray, np.ndarray]:
    """At the first touching knot: the tip frame's rotation in the gripper frame, and the
    plan's contact normal in the tip frame, both from the plan file (the tip frame has the
    sensor frame's orientation, which the plan records)."""
    k = int(np.argmax(plan.sticks[stick].contact_active))
    r_ws = Rotation.from_quat(plan.sticks[stick].sensor_quaternion[k], scalar_first=True)
    r_wg = Rotation.from_quat(plan.base_quaternion[k], scalar_first=True).as_matrix()
    r_gs = r_wg.T @ r_ws.as_matrix()
    normal = r_ws.inv().apply(plan.sticks[stick].contact_normal[k])
    return r_gs, normal / np.linalg.norm(normal)


def _normal_in_tip_frame(plan: Plan, stick: int) -> np.ndarray:
    """The plan's contact normal at the first touching knot, in the tip frame there."""
    return _touch_in_tip_frame(plan, stick)[1]


def _across_in_tip_frame(plan: Plan, stick: int) -> np.ndarray:
    """In the tip frame at the touch: the unit direction across the roll axis (gripper frame)
    and the normal."""
    r_gs, normal = _touch_in_tip_frame(plan, stick)
    axis_in_tip = r_gs.T @ np.asarray(plan.options["roll"]["axis"])
    across = np.cross(axis_in_tip, normal)
    return across / np.linalg.norm(across)


def _shape(geom, item: dict) -> None:
    import mujoco

    half = 0.5 * np.asarray(item["dimensions"])
    shape = item["shape"]
    if shape == "box":
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_BOX, half
    elif shape == "ellipsoid":
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_ELLIPSOID, half
    elif shape == "sphere":
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_SPHERE, [half[0], 0.0, 0.0]
    elif shape in ("cylinder", "capsule"):
        k = "xyz".index(item["axis"])
        radius = half[(k + 1) % 3]
        length = half[k] - (radius if shape == "capsule" else 0.0)
        geom.type = (
            mujoco.mjtGeom.mjGEOM_CYLINDER if shape == "cylinder" else mujoco.mjtGeom.mjGEOM_CAPSULE
        )
        geom.size = [radius, length, 0.0]
        geom.quat = {
            "x": [0.5**0.5, 0.0, 0.5**0.5, 0.0],
            "y": [0.5**0.5, -(0.5**0.5), 0.0, 0.0],
            "z": [1.0, 0.0, 0.0, 0.0],
        }[item["axis"]]
    else:
        raise ConfigError(f"item shape {shape!r} has no MuJoCo geom")


def initial_qpos(robot: Robot, scene: VerificationScene, plan: Plan) -> NDArray[np.float64]:
    """The scene's ``qpos`` at the plan's first knot: loops closed by Pinocchio, item at rest."""
    import mujoco

    model = scene.model
    joints = np.array([plan.sticks[k].joints[0] for k in (0, 1)])
    closed = close_loops(robot, actuated_configuration(robot, joints))
    qpos = np.zeros(model.nq)
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            adr = model.jnt_qposadr[j]
            item = name == "item_free"
            qpos[adr : adr + 3] = plan.object_position[0] if item else plan.base_position[0]
            qpos[adr + 3 : adr + 7] = plan.object_quaternion[0] if item else plan.base_quaternion[0]
        elif name.endswith(("_sock", "_sock_across", "_shelf")):
            continue  # the compliant socks and shelf start unloaded
        else:
            qpos[model.jnt_qposadr[j]] = closed.q[joint_index(robot, name)]
    return qpos
