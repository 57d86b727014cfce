r"""Everything the optimiser needs of one stick, as one CasADi ``Function``.

Inputs (gripper frame G, SI units):

- ``x = (d, alpha, beta)``: platform travel and the two pivot angles of the URDF tree;
- ``xdot``: their rates;
- ``f``: force applied by the stick on the item at the contact [N];
- ``tau_n``: torsional moment about ``n`` applied by the stick on the item [N m] (soft finger);
- ``n``: unit contact normal into the item;
- ``g_eff``: apparent gravity in G, :math:`R^T(g - a)` [m/s^2].

Outputs: the tip (sphere centre) and contact point :math:`p_c = p_{tip} + r_{sock} n`; the
unit stick direction in the pivot frame; the sensor wrench; servo angles, margins, rates and
torques; the platform force; the unit stick direction in G; the sensor frame's rotation and
origin in G; the tip's velocity and the rod's angular velocity in G.

**Sensor wrench**: the load on the stick below the sensor, about the sensor origin, in the
sensor frame S: :math:`F = -f + m_{rod} g_{eff}`,
:math:`\tau = (p_c - p_s)\times(-f) - \tau_n n + (p_{rod} - p_s)\times m_{rod} g_{eff}`,
then :math:`(R_S^T F, R_S^T \tau)`. The model takes the sensor as the stick's only support
(the pivot and linkages act above its measuring flange), which is what gives tip forces their
lever arm :math:`l_c + h_{ft}` on the sensor torque.

**Servo torques** by virtual work: the contact wrench gives generalised forces
:math:`Q = J_c^T(-f) + J_\omega^T(-\tau_n n)` on ``(d, alpha, beta)``; with
:math:`\Theta = \partial\theta/\partial(\alpha, \beta)` from the closed-form loop closure,
the torque the load puts on the horns is :math:`\tau_\theta = \Theta^{-T} Q_{\alpha\beta}` and
the servo rates are :math:`\dot\theta = \Theta\, (\dot\alpha, \dot\beta)`.
"""

from __future__ import annotations

import weakref

import casadi as ca
import numpy as np

from hashi_plan.primitives.core.casadi_model import CasadiKinematics
from hashi_plan.primitives.core.stick_casadi import servo_angles
from hashi_plan.robot.configuration import joint_index
from hashi_plan.robot.geometry import rod_length
from hashi_plan.robot.model import Robot

#: Tree coordinates of a stick, in the order of the optimiser's state.
TREE_JOINTS = ("platform", "pivot_pitch", "pivot_yaw")


def rod_mass(robot: Robot) -> tuple[float, float]:
    """Mass of the rod below the sensor [kg] and its centre's distance from the pivot along the
    stick axis toward the tip [m]."""
    g = robot.geometry
    length = rod_length(g)
    mass = g.masses["stick_density"] * np.pi * g.stick_radius**2 * length
    return float(mass), 0.5 * (g.stick_length - g.ft_sensor_offset)


#: Each robot's two stick functions, built on first use: building one takes 50-60 ms (the
#: Pinocchio translation and the loop closure's derivatives), and a multi-stroke roll builds
#: some twenty problems on the same robot. Keyed by the robot object's id, with a weak
#: reference that tells a live robot from a new one at a reused id.
_FUNCTIONS: dict[int, tuple[weakref.ref, dict]] = {}


def stick_function(robot: Robot, stick: int) -> ca.Function:
    """The symbolic model of ``stick`` (0 or 1); see the module docstring for the signature.

    The function is built once per robot object and shared (CasADi functions are immutable).
    """
    functions = _functions(robot)
    if stick not in functions:
        functions[stick] = _build_stick_function(robot, stick)
    return functions[stick]


def shaft_stick_function(robot: Robot, stick: int) -> ca.Function:
    r"""The model of ``stick`` touching the item on its shaft, ``along`` [m] up the rod from
    the tip (the lift's shelf): :func:`stick_function` with one more input, ``along``, and
    the contact on the rod's cylinder, :math:`p_c = p_{tip} - s\,u + r_{rod}\,n`, ``n``
    normal to the rod. The sensor's lever and the servos' load follow the contact up the rod;
    ``tip_velocity`` is still the tip's. Built once per robot, like :func:`stick_function`."""
    functions = _functions(robot)
    key = ("shaft", stick)
    if key not in functions:
        functions[key] = _build_stick_function(robot, stick, shaft=True)
    return functions[key]


def wrench_function(robot: Robot, stick: int) -> ca.Function:
    """``wrench(x, f, n, g_eff)``: the sensor wrench of :func:`stick_function` alone, with no
    torsion and the rod at rest, for callers that evaluate it over many columns at once
    (``wrench_function(robot, 0).map(N)``). Built from the stick function's own expression, so
    the numbers are its; kept like it, once per robot."""
    functions = _functions(robot)
    key = ("wrench", stick)
    if key not in functions:
        x, f, n, g_eff = (ca.SX.sym(name, 3) for name in ("x", "f", "n", "g_eff"))
        outputs = stick_function(robot, stick)(x, ca.SX.zeros(3), f, 0.0, n, g_eff)
        functions[key] = ca.Function(
            f"stick{stick}_wrench",
            [x, f, n, g_eff],
            [outputs[3]],
            ["x", "f", "n", "g_eff"],
            ["wrench"],
        )
    return functions[key]


def wrench_affine_function(robot: Robot, stick: int) -> ca.Function:
    """``(w0, J) = affine(x, n, g_eff)``: :func:`wrench_function` as the affine map it is in
    the contact force, ``wrench = w0 + J f`` (``w0`` the rod's own load ``(6,)``, ``J`` its
    Jacobian in ``f`` ``(6, 3)``), for an estimator that inverts it; one evaluation instead of
    four. Built from the same expression, once per robot."""
    functions = _functions(robot)
    key = ("wrench_affine", stick)
    if key not in functions:
        x, f, n, g_eff = (ca.SX.sym(name, 3) for name in ("x", "f", "n", "g_eff"))
        wrench = wrench_function(robot, stick)(x, f, n, g_eff)
        at_rest = ca.substitute(wrench, f, ca.SX.zeros(3))
        jacobian = ca.substitute(ca.jacobian(wrench, f), f, ca.SX.zeros(3))
        functions[key] = ca.Function(
            f"stick{stick}_wrench_affine",
            [x, n, g_eff],
            [at_rest, jacobian],
            ["x", "n", "g_eff"],
            ["w0", "J"],
        )
    return functions[key]


def _functions(robot: Robot) -> dict:
    """The functions kept for ``robot`` (see :data:`_FUNCTIONS`)."""
    key = id(robot)
    entry = _FUNCTIONS.get(key)
    if entry is None or entry[0]() is not robot:
        entry = (weakref.ref(robot, lambda _: _FUNCTIONS.pop(key, None)), {})
        _FUNCTIONS[key] = entry
    return entry[1]


def _build_stick_function(robot: Robot, stick: int, *, shaft: bool = False) -> ca.Function:
    model = robot.pin_model
    g = robot.geometry
    kin = robot.sticks[stick]
    x = ca.SX.sym("x", 3)
    xdot = ca.SX.sym("xdot", 3)
    f = ca.SX.sym("f", 3)
    tau_n = ca.SX.sym("tau_n")
    n = ca.SX.sym("n", 3)
    g_eff = ca.SX.sym("g_eff", 3)

    q = ca.SX.zeros(model.nq)
    for i, name in enumerate(TREE_JOINTS):
        q[joint_index(robot, f"s{stick}_{name}")] = x[i]
    fk = CasadiKinematics(model)
    joints = fk.joints(q)
    tip = fk.frame(q, f"s{stick}_tip", joints)
    sensor = fk.frame(q, f"s{stick}_ft_sensor", joints)
    platform = fk.frame(q, f"s{stick}_platform", joints)
    gimbal = fk.frame(q, f"s{stick}_gimbal", joints)
    stick_frame = fk.frame(q, f"s{stick}_stick", joints)

    axis_g = stick_frame.rotation[:, 2]  # unit stick direction in G
    u_pivot = platform.rotation.T @ axis_g  # ... in the pivot frame
    theta_p, theta_y, margins = servo_angles(kin, u_pivot)
    theta = ca.vertcat(theta_p, theta_y)

    along = ca.SX.sym("along")
    if shaft:  # on the rod's cylinder, `along` up from the tip
        contact = tip.translation - along * axis_g + g.stick_radius * n
    else:  # on the sock
        contact = tip.translation + g.sock_radius * n
    m_rod, rod_centre = rod_mass(robot)
    rod_point = stick_frame.translation + rod_centre * axis_g
    force_on_stick = -f + m_rod * g_eff
    torque_on_stick = (
        ca.cross(contact - sensor.translation, -f)
        - tau_n * n
        + ca.cross(rod_point - sensor.translation, m_rod * g_eff)
    )
    wrench = ca.vertcat(sensor.rotation.T @ force_on_stick, sensor.rotation.T @ torque_on_stick)

    # Generalised forces of the contact wrench on (d, alpha, beta).
    j_contact = ca.jacobian(contact, x)
    omega_axes = ca.horzcat(ca.SX.zeros(3), platform.rotation[:, 0], gimbal.rotation[:, 1])
    generalised = j_contact.T @ (-f) + omega_axes.T @ (-tau_n * n)
    big_theta = ca.jacobian(theta, x[1:])
    servo_torque = ca.solve(big_theta.T, generalised[1:])
    servo_rate = big_theta @ xdot[1:]
    # n is an input: the sock contact's Jacobian is the tip's; a shaft contact's is not
    tip_velocity = (ca.jacobian(tip.translation, x) if shaft else j_contact) @ xdot
    # the rod's (and sock's) angular velocity in G: the pivot's two axes at their rates
    angular_velocity = omega_axes @ xdot

    inputs = [x, xdot, f, tau_n, n, g_eff] + ([along] if shaft else [])
    names = ["x", "xdot", "f", "tau_n", "n", "g_eff"] + (["along"] if shaft else [])
    return ca.Function(
        f"stick{stick}_shaft" if shaft else f"stick{stick}",
        inputs,
        [
            tip.translation,
            contact,
            u_pivot,
            wrench,
            theta,
            margins,
            servo_rate,
            servo_torque,
            generalised[0],
            axis_g,
            sensor.rotation,
            sensor.translation,
            tip_velocity,
            angular_velocity,
        ],
        names,
        [
            "tip",
            "contact",
            "u",
            "wrench",
            "theta",
            "margins",
            "servo_rate",
            "servo_torque",
            "platform_force",
            "axis",
            "sensor_rotation",
            "sensor_origin",
            "tip_velocity",
            "angular_velocity",
        ],
    )


def tree_coordinates(robot: Robot, stick: int, joints: np.ndarray) -> np.ndarray:
    """Closed-form joints ``(..., 3)`` (travel, pitch, yaw) -> tree coordinates
    ``(..., 3)`` (travel, pivot_pitch, pivot_yaw) via the stick direction.

    The URDF pivot is ``R_x(alpha) R_y(beta)``, so ``u = (sin b, -sin a cos b, cos a cos b)``.
    """
    u = robot.sticks[stick].direction(joints)
    alpha = np.arctan2(-u[..., 1], u[..., 2])
    beta = np.arcsin(np.clip(u[..., 0], -1.0, 1.0))  # |u_x| <= 1 but for round-off
    return np.stack([np.asarray(joints)[..., 0], alpha, beta], axis=-1)
