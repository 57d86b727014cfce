"""The stick's loop closure in CasADi: servo angles as exact functions of the pivot angles.

The optimiser's per-stick coordinates are those of the URDF tree as Pinocchio sees it:
platform travel and the two pivot (Cardan) angles. The stick direction comes from the
translated model; each horn angle then follows in closed form from the direction
(:meth:`hashi_plan.kinematics.horn.Horn.angle`, the same code with CasADi operations), so the
loops are eliminated exactly and the servo limits become constraints on true functions of the
decision variables.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca

from hashi_plan.kinematics.stick import StickKinematics

CASADI_OPS = SimpleNamespace(sqrt=ca.sqrt, maximum=ca.fmax, arctan2=ca.atan2)


def servo_angles(kin: StickKinematics, u_in_pivot: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Pitch and yaw horn angles [rad] for the unit stick direction ``u`` (pivot frame).

    Returns:
        ``(theta_pitch, theta_yaw, margins)`` with ``margins`` the two circle-intersection
        margins [m^2], which must stay positive (the loop can close).
    """
    ux, uy, uz = u_in_pivot[0], u_in_pivot[1], u_in_pivot[2]
    theta_p, margin_p = kin.pitch.angle(ux, uy, uz, ops=CASADI_OPS)
    theta_y, margin_y = kin.yaw.angle(ux, uy, uz, ops=CASADI_OPS)
    return theta_p, theta_y, ca.vertcat(margin_p, margin_y)
