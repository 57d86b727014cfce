"""What every re-check shares: the tolerances, the kinds of check, a finding, the findings
of one re-check as they are collected, and the numbers one plan's checks share
(:func:`hashi_plan.plan.check.check_plan` runs them)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from scipy.spatial.transform import Rotation

from hashi_plan.plan.phases import phase_mask
from hashi_plan.plan.schema import Plan

#: Tolerances of the re-check: positions [m], forces [N], torques [N m], and relative slack on
#: rates and servo torques, which the file only gives through finite differences and the
#: tip-point Jacobian.
TOL = {"position": 1e-6, "force": 1e-6, "torque": 1e-7, "rate": 0.03, "servo_torque": 0.05}


class Check(StrEnum):
    """Every constraint :func:`check_plan` re-checks (the value: how a finding names it)."""

    BASE_AT_REST = "base at rest while rolling"
    COMMON_SPIN = "rods' common spin"
    ITEM_PATH = "item path against its velocity"
    ITEM_TURN = "item turn against its angular velocity"
    JOINT_RANGE = "joint range"
    LINKAGE = "horn loops closed"
    TIP_KINEMATICS = "kinematics (tip)"
    TICKS = "ticks"
    TICK_LIMITS = "tick limits"
    HORN_SPEED = "horn speed"
    PLATFORM_SPEED = "platform speed"
    SERVO_TORQUE = "servo torque"
    PLATFORM_FORCE = "platform force"
    FORCE_NOT_TOUCHING = "force while not touching"
    CONTACT_ON_SOCK = "contact point on the sock"
    CONTACT_ON_SHAFT = "contact point on the shaft"
    PENETRATION = "contact penetration"
    NORMAL_FORCE = "normal force >= 0"
    LEAST_SQUEEZE = "least squeeze off the support"
    LEAST_NORMAL_FORCE = "least normal force in hand"
    FRICTION_CONE = "friction cone"
    TORSION_CONE = "torsional friction"
    SLIDING_TORSION = "sliding torsion"
    DAMAGE_FORCE = "damage force"
    SENSOR_MODEL = "sensor wrench model"
    SENSOR_FORCE = "sensor force limit"
    SENSOR_TORQUE = "sensor torque limit"
    SHAFT_CLEARANCE = "shaft clearance"
    SHELF_PARALLEL = "shelf along the item's face"
    SHELF_CLEARANCE = "shelf clearance"
    CONTAINER_WALL = "container wall clearance"
    CONTAINER_RIM = "container rim clearance"
    RACK_SLOT = "rack slot clearance"
    RACK_FLOOR = "rack floor clearance"
    SUPPORT_CLEARANCE = "support clearance"
    SOCKS_APART = "socks apart"
    RODS_APART = "rods apart"
    SUPPORT_AFTER_LIFT = "support force after lift-off"
    SUPPORT_NORMAL = "support normal force >= 0"
    SUPPORT_CONE = "support friction cone"
    SLIDING_FRICTION = "sliding friction on the support"
    SLIDING_FRICTION_MOMENT = "sliding friction's moment on the support"
    FORCE_BALANCE = "item force balance"
    MOMENT_BALANCE = "item moment balance"


@dataclass(frozen=True)
class Finding:
    """One violated constraint, where it is exceeded most.

    Attributes:
        check: which constraint.
        stick: the stick it concerns, or ``None`` (the item, the support, both sticks).
        knot: the knot where it is exceeded most; time: that knot's time [s].
        excess: how far past its limit it is there, in the check's unit (m, N, N m, rad,
            rad/s, ticks; for a rate or a servo torque, past the limit and its allowance; for
            the horn loops, how many knots have none).
        tolerance: how far past its limit the check lets a value go (same unit).
        detail: what tells one finding of a check from another (a shaft point's height, a
            servo's role, a joint), or why a pose has no kinematics.
    """

    check: Check
    stick: int | None
    knot: int
    time: float
    excess: float
    tolerance: float
    detail: str = ""

    def __str__(self) -> str:
        where = "" if self.stick is None else f"stick {self.stick} "
        detail = f" ({self.detail})" if self.detail else ""
        return (
            f"{where}{self.check.value}{detail} exceeded by {self.excess:.3g} "
            f"at t = {self.time:.3f} s"
        )


class Findings:
    """The findings of one re-check, collected as the checks run."""

    def __init__(self, plan: Plan) -> None:
        self.t = plan.t
        self.found: list[Finding] = []

    def report(
        self, check: Check, excess, tol: float, stick: int | None = None, detail: str = ""
    ) -> None:
        """Report ``check`` where ``excess`` (per knot or interval, first axis) passes ``tol``."""
        excess = np.asarray(excess, dtype=float)
        if excess.size and np.max(excess) > tol:
            k = int(np.unravel_index(np.argmax(excess), excess.shape)[0])
            worst = float(np.max(excess))
            self.found.append(Finding(check, stick, k, float(self.t[k]), worst, tol, detail))


@dataclass(frozen=True)
class CheckContext:
    """What the checks of one plan share, computed once."""

    lim: dict
    item: dict
    geo: dict
    r_wg: np.ndarray  # gripper to world, per knot
    r_wi: np.ndarray  # item to world, per knot
    g_eff: np.ndarray  # the item's apparent gravity, world
    rod_g: np.ndarray  # the rods' apparent gravity (the gripper's), world
    mu: float
    mu_t: float
    mu_s: float
    dt: np.ndarray
    held_up: np.ndarray  # where a grasp holds the item up (its least squeeze applies)
    strokes: np.ndarray  # rolling
    flipping: np.ndarray  # turning over
    shaft_sets: tuple  # (heights, where, only while touching)


def check_context(plan: Plan) -> CheckContext:
    """The numbers ``plan``'s checks share, computed once."""
    lim, item = plan.limits, plan.item
    gravity = np.asarray(lim["gravity"])
    return CheckContext(
        lim=lim,
        item=item,
        geo=plan.geometry,
        r_wg=rotations(plan.base_quaternion),
        r_wi=rotations(plan.object_quaternion),
        g_eff=gravity - plan.object_acceleration,
        # the gripper's (Plan.base_accelerations: the file's, or the item's while it moves
        # with the gripper, zero while it moves in a gripper at rest)
        rod_g=gravity - plan.base_accelerations,
        mu=item["friction"] / lim["friction_margin"],
        mu_t=item["torsional_friction"] / lim["friction_margin"],
        mu_s=item["support_friction"] / lim["friction_margin"],
        dt=np.diff(plan.t),
        held_up=phase_mask(plan.phases, "held_up"),
        strokes=phase_mask(plan.phases, "rolling"),
        flipping=phase_mask(plan.phases, "turning"),
        # the shaft points and where they apply: the roll's and the flip's while a contact
        # holds the item, the grasp's (and its reversal's) at every knot; plans written
        # before a set was recorded have none of it
        shaft_sets=(
            (lim.get("shaft_heights") or (), phase_mask(plan.phases, "in_hand"), True),
            (lim.get("grasp_shaft_heights") or (), phase_mask(plan.phases, "grasp_line"), False),
        ),
    )


def rotations(quaternions_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(K, 3, 3)`` of quaternions ``(K, 4)`` (w, x, y, z)."""
    return Rotation.from_quat(quaternions_wxyz, scalar_first=True).as_matrix()
