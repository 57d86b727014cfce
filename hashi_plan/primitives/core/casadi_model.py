"""Pinocchio model -> CasADi SX forward kinematics.

Written by hand because the PyPI ``pin`` wheels ship no ``pinocchio.casadi`` (Pinocchio issue
2759). The translator walks the loaded model exactly as Pinocchio's forward pass does,

.. math::  {}^oM_i = {}^oM_{\\lambda(i)}\\; M^{\\text{joint}}_i\\; M_i(q_i), \\qquad
           {}^oM_f = {}^oM_{\\text{parent}(f)}\\; M^{\\text{frame}}_f,

with :math:`M_i(q)` the joint's motion: a rotation about, or a translation along, its axis. It
supports the joint types HASHI's URDF produces (revolute and prismatic about a coordinate axis
or an unaligned one) and refuses any other with the list of supported types.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.errors import ConfigError, InputError

_AXIS = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
SUPPORTED = (
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelRevoluteUnaligned",
    "JointModelPrismaticUnaligned",
)


@dataclass(frozen=True)
class Placement:
    """A rigid transform with symbolic entries: ``x_parent = rotation @ x_child + translation``."""

    rotation: ca.SX
    translation: ca.SX

    def __mul__(self, other: Placement) -> Placement:
        return Placement(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def act(self, point: ca.SX | np.ndarray) -> ca.SX:
        """Map a point from the child frame to the parent frame."""
        return self.rotation @ point + self.translation


def _constant(se3) -> Placement:
    return Placement(ca.SX(se3.rotation), ca.SX(se3.translation))


def _rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues' formula for a unit axis."""
    k = ca.SX(axis)
    skew = ca.vertcat(
        ca.horzcat(0, -k[2], k[1]), ca.horzcat(k[2], 0, -k[0]), ca.horzcat(-k[1], k[0], 0)
    )
    return ca.SX.eye(3) + ca.sin(angle) * skew + (1 - ca.cos(angle)) * (skew @ skew)


def _joint_motion(joint, q_i: ca.SX) -> Placement:
    name = joint.shortname()
    if name not in SUPPORTED:
        raise ConfigError(f"joint type {name} has no CasADi translation; supported: {SUPPORTED}")
    if name.endswith("Unaligned"):
        axis = np.asarray(joint.extract().axis, dtype=float).ravel()
    else:
        axis = np.array(_AXIS[name[-1]])
    if name.startswith("JointModelR"):
        return Placement(_rotation(axis, q_i), ca.SX.zeros(3))
    return Placement(ca.SX.eye(3), ca.SX(axis) * q_i)


class CasadiKinematics:
    """Symbolic forward kinematics of a Pinocchio model (revolute and prismatic joints only).

    Args:
        model: a ``pinocchio.Model`` whose joints all have one coordinate.

    Example:
        >>> kin = CasadiKinematics(robot.pin_model)
        >>> q = ca.SX.sym("q", robot.pin_model.nq)
        >>> tip = kin.frame(q, "s0_tip").translation      # SX 3-vector
    """

    def __init__(self, model) -> None:
        self.model = model
        for i in range(1, model.njoints):
            if model.joints[i].shortname() not in SUPPORTED:
                raise ConfigError(
                    f"joint {model.names[i]!r} is a {model.joints[i].shortname()}, which has no "
                    f"CasADi translation; supported: {SUPPORTED}"
                )

    def joints(self, q: ca.SX) -> list[Placement]:
        """World placement of every joint frame, index 0 being the universe."""
        model = self.model
        if q.shape[0] != model.nq:
            raise InputError(f"q must have {model.nq} entries, got {q.shape[0]}")
        placements = [Placement(ca.SX.eye(3), ca.SX.zeros(3))]
        for i in range(1, model.njoints):
            joint = model.joints[i]
            local = _constant(model.jointPlacements[i]) * _joint_motion(joint, q[joint.idx_q])
            placements.append(placements[model.parents[i]] * local)
        return placements

    def frame(self, q: ca.SX, name: str, joints: list[Placement] | None = None) -> Placement:
        """World placement of a named frame (a link's BODY frame)."""
        import pinocchio as pin

        if not self.model.existFrame(name, pin.BODY):
            raise InputError(f"no frame {name!r} in the model")
        frame = self.model.frames[self.model.getFrameId(name, pin.BODY)]
        parent = (joints if joints is not None else self.joints(q))[frame.parentJoint]
        return parent * _constant(frame.placement)

    def function(self, frames: list[str]) -> ca.Function:
        """A ``casadi.Function`` ``q -> (R_f1, p_f1, R_f2, p_f2, ...)`` for the named frames."""
        q = ca.SX.sym("q", self.model.nq)
        joints = self.joints(q)
        outputs, names = [], []
        for name in frames:
            placement = self.frame(q, name, joints)
            outputs += [placement.rotation, placement.translation]
            names += [f"R_{name}", f"p_{name}"]
        return ca.Function("frames", [q], outputs, ["q"], names)
