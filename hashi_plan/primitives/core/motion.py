"""Prescribed gripper (base) motion: what the arm does while the gripper holds the item.

A motion is a sequence of segments, each a minimum-jerk profile
:math:`s(\\tau) = 10\\tau^3 - 15\\tau^4 + 6\\tau^5` over its duration (zero velocity and
acceleration at both ends, peak speed :math:`1.875\\,D/T`):

- ``hold``: the gripper stays put;
- ``translate``: the gripper origin moves by a world vector ``D``;
- ``rotate``: the gripper turns by ``angle`` about a unit axis fixed in the gripper frame,
  through a point fixed in the gripper frame (the tool centre point, so the held item turns in
  place).

Sampling gives the pose and its analytic first and second derivatives; angular rates are body
rates (expressed in the gripper frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError

SEGMENT_KINDS = ("hold", "translate", "rotate")


@dataclass(frozen=True)
class Segment:
    """One piece of a base motion.

    Attributes:
        kind: ``"hold"``, ``"translate"`` or ``"rotate"``.
        duration: [s], positive.
        displacement: world translation of the gripper origin (``translate``) [m].
        axis: unit rotation axis in the gripper frame (``rotate``).
        angle: rotation angle (``rotate``) [rad].
        pivot: point in the gripper frame that stays fixed while rotating [m].
    """

    kind: str
    duration: float
    displacement: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    angle: float = 0.0
    pivot: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class BaseState:
    """Gripper pose and derivatives at one instant (world frame unless stated).

    Attributes:
        position: gripper origin [m].
        rotation: 3x3 gripper-to-world rotation.
        velocity: of the origin [m/s].
        acceleration: of the origin [m/s^2].
        omega: body angular velocity, gripper frame [rad/s].
        alpha: body angular acceleration, gripper frame [rad/s^2].
    """

    position: NDArray[np.float64]
    rotation: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    omega: NDArray[np.float64]
    alpha: NDArray[np.float64]

    def point_acceleration(self, point_in_gripper: ArrayLike) -> NDArray[np.float64]:
        """World acceleration of a point fixed in the gripper frame [m/s^2]."""
        r = np.asarray(point_in_gripper, dtype=float)
        local = np.cross(self.alpha, r) + np.cross(self.omega, np.cross(self.omega, r))
        return self.acceleration + self.rotation @ local


@dataclass(frozen=True)
class BaseMotion:
    """A prescribed gripper motion starting at ``start_position``, ``start_rotation``.

    Attributes:
        start_position: gripper origin in the world at t = 0 [m].
        start_rotation: 3x3 gripper-to-world rotation at t = 0.
        segments: the motion's segments, in order.
    """

    start_position: tuple[float, float, float]
    start_rotation: tuple[tuple[float, ...], ...]
    segments: tuple[Segment, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        for segment in self.segments:
            if segment.kind not in SEGMENT_KINDS:
                raise InputError(f"segment kind {segment.kind!r}; valid: {SEGMENT_KINDS}")
            if not segment.duration > 0.0:
                raise InputError(f"segment duration must be positive, got {segment.duration}")
            if segment.kind == "rotate" and not np.isclose(np.linalg.norm(segment.axis), 1.0):
                raise InputError(f"rotation axis must be a unit vector, got {segment.axis}")

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(sum(s.duration for s in self.segments))

    def sample(self, t: float) -> BaseState:
        """The gripper state at time ``t`` [s] (held at the ends outside ``[0, duration]``)."""
        position = np.array(self.start_position, dtype=float)
        rotation = np.array(self.start_rotation, dtype=float)
        zero = np.zeros(3)
        start = 0.0
        for segment in self.segments:
            end = start + segment.duration
            tau = min(max((t - start) / segment.duration, 0.0), 1.0)
            s, ds, dds = min_jerk(tau, segment.duration)
            inside = start <= t < end
            if segment.kind == "translate":
                d = np.asarray(segment.displacement, dtype=float)
                if inside:
                    return BaseState(position + s * d, rotation, ds * d, dds * d, zero, zero)
                position = position + s * d
            elif segment.kind == "rotate":
                axis = np.asarray(segment.axis, dtype=float)
                pivot = np.asarray(segment.pivot, dtype=float)
                pivot_world = position + rotation @ pivot
                turned = rotation @ Rotation.from_rotvec(axis * segment.angle * s).as_matrix()
                if inside:
                    omega, alpha = axis * segment.angle * ds, axis * segment.angle * dds
                    state = BaseState(
                        pivot_world - turned @ pivot, turned, zero, zero, omega, alpha
                    )
                    # The origin moves on a circle about the pivot: its own velocity and
                    # acceleration follow from the rigid-body formula with r = -pivot.
                    velocity = turned @ np.cross(omega, -pivot)
                    acceleration = state.point_acceleration(-pivot)
                    return BaseState(state.position, turned, velocity, acceleration, omega, alpha)
                position, rotation = pivot_world - turned @ pivot, turned
            start = end
        return BaseState(position, rotation, zero, zero, zero, zero)


def min_jerk(tau, duration: float = 1.0):
    r"""The minimum-jerk law, the one every prescribed motion follows: progress from 0 to 1
    at rest at both ends, :math:`s = 10\tau^3 - 15\tau^4 + 6\tau^5`, and its first two time
    derivatives over a motion of ``duration`` [s]: :math:`\dot s = 30\tau^2(1-\tau)^2 / T`
    [1/s], :math:`\ddot s = 60\tau(1-\tau)(1-2\tau) / T^2` [1/s^2]. Its peak rate is
    :math:`15/8` of the mean, at :math:`\tau = 1/2`.

    Args:
        tau: normalised time ``t / T`` in [0, 1], a float or an array.
        duration: ``T`` [s].

    Returns:
        ``(s, ds, dds)``, each of ``tau``'s shape.
    """
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / duration
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / duration**2
    return s, ds, dds


def protocol_segments(
    lift: float,
    *,
    translate: float = 0.0,
    speed: float = 0.2,
    cycles: int = 0,
    rotate: bool = False,
    pivot: tuple[float, float, float] = (0.0, 0.0, 0.0),
    lift_time: float = 1.0,
) -> tuple[Segment, ...]:
    """The paper's grasp protocol as segments after the squeeze.

    Lift by ``lift`` (world +z); then ``cycles`` times translate by ``translate`` along the
    world x axis and back with a peak speed of ``speed``; with ``rotate``, turn the gripper
    90 degrees about its y axis and back, then about its z axis and back, about ``pivot``.

    Args:
        lift: lift height [m] (the paper: 0.25).
        translate: translation distance per leg [m] (the paper: 0.20).
        speed: peak speed of a translation leg [m/s] (the paper: 0.2).
        cycles: number of there-and-back cycles (the paper: 3).
        rotate: add the rotation trials.
        pivot: the point held in place while rotating, gripper frame [m].
        lift_time: duration of the lift [s].
    """
    segments = [Segment("translate", lift_time, displacement=(0.0, 0.0, lift))]
    if cycles and translate:
        leg = 1.875 * translate / speed  # minimum-jerk peak speed is 1.875 D / T
        for _ in range(cycles):
            segments.append(Segment("translate", leg, displacement=(translate, 0.0, 0.0)))
            segments.append(Segment("translate", leg, displacement=(-translate, 0.0, 0.0)))
    if rotate:
        quarter = 0.5 * np.pi
        for axis in ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
            for sign in (1.0, -1.0):
                segments.append(
                    Segment("rotate", 1.5, axis=axis, angle=sign * quarter, pivot=pivot)
                )
    return tuple(segments)
