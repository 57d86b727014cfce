r"""How an item moves when it turns over on the support about a horizontal axis, without slip.

The flip pinches the item on its grasp line (world ``x``, through the centre of mass) and turns
it about that line while its lowest point stays on the support. For a convex item turned by
:math:`\theta` about ``x``, let :math:`h(\theta)` be the depth of its lowest point below the
centre of mass, the support function in the downward direction,
:math:`h(\theta) = \max_u\, u\cdot R(\theta)^T(-\hat z)` (:meth:`hashi_plan.items.Item.support`).
Then, exactly, for any convex shape:

- the centre is at height :math:`z = z_s + h(\theta)`;
- the lowest point lies :math:`-h'(\theta)` from the centre along ``y`` (one-sided derivatives
  at a kink of :math:`h` give the two ends of a face lying flat on the support);
- no slip (the material point on the support is at rest, :math:`\dot p + \omega\times(c - p)
  = 0` with :math:`\omega = \dot\theta\hat x`) gives :math:`\dot y = -\dot\theta\,h(\theta)`,
  so :math:`y(\theta) = y_0 - \int_0^\theta h(\phi)\,d\phi`.

A round profile (an ellipsoid or sphere about a principal axis, a cylinder about its own axis)
rolls; a profile with corners (a box, a cylinder or capsule across its axis) pivots about one
edge until the next face lies flat, then about the next. The turn follows a minimum-jerk law per
such stage, at rest where a face lies flat, so the support point's jump between corners happens
at rest. :math:`h` is closed-form per shape; its derivatives here are finite differences of it
(second order, errors below 1e-9 m), and the integral is adaptive quadrature.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.items import Item
from hashi_plan.primitives.core.motion import min_jerk

X = np.array([1.0, 0.0, 0.0])
_STEP = 1e-5  # finite-difference step of h [rad]


@dataclass(frozen=True)
class TumblePath:
    """The item's motion over the flip, world frame, at K knots.

    Attributes:
        times: [s]; theta, rate, spin: the turn about world x [rad, rad/s, rad/s^2].
        rotation: item-to-world rotations, ``(K, 3, 3)``.
        centre, velocity, acceleration: of the centre of mass [m, m/s, m/s^2], ``(K, 3)``.
        support: the two ends of the item's lowest points on the support, ``(K, 2, 3)`` [m]
            (equal unless a face lies flat).
        stages: the turn at which each stage ends [rad].
    """

    times: NDArray[np.float64]
    theta: NDArray[np.float64]
    rate: NDArray[np.float64]
    spin: NDArray[np.float64]
    rotation: NDArray[np.float64]
    centre: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    support: NDArray[np.float64]
    stages: tuple[float, ...]


def depth(item: Item, r_wi0: NDArray[np.float64], theta: float) -> float:
    """Depth of the lowest point below the centre after turning ``r_wi0`` by ``theta`` about
    world x [m]."""
    r_wi = Rotation.from_rotvec(theta * X).as_matrix() @ r_wi0
    return item.support(r_wi.T @ np.array([0.0, 0.0, -1.0]))


def _slopes(item: Item, r_wi0, theta: float, lo: float, hi: float) -> tuple[float, float, float]:
    """:math:`h'` from the left and from the right, and :math:`h''`, at ``theta`` in the stage
    ``[lo, hi]``: central differences inside it, one-sided ones (second order) near its ends,
    so that no stencil crosses a kink. At an end itself, the two slopes are the two sides of
    the kink (the ends of the face lying flat) and :math:`h''` is 0 (the path is at rest)."""
    e = _STEP
    h = lambda j: depth(item, r_wi0, theta + j * e)  # noqa: E731
    left = (3 * h(0) - 4 * h(-1) + h(-2)) / (2 * e)
    right = (-3 * h(0) + 4 * h(1) - h(2)) / (2 * e)
    low, high = min(lo, hi), max(lo, hi)
    if theta <= low + 1e-12 or theta >= high - 1e-12:
        return left, right, 0.0
    if theta - low < 2 * e:
        return right, right, (2 * h(0) - 5 * h(1) + 4 * h(2) - h(3)) / e**2
    if high - theta < 2 * e:
        return left, left, (2 * h(0) - 5 * h(-1) + 4 * h(-2) - h(-3)) / e**2
    central = (h(1) - h(-1)) / (2 * e)
    return central, central, (h(1) - 2 * h(0) + h(-1)) / e**2


def check_flip_axis(item: Item, r_wi0: NDArray[np.float64]) -> None:
    """Refuse a turn about world x unless x is one of the item's principal axes (then the
    lowest point stays in the plane through the centre across x).

    Raises:
        PlanningError: the item's axes are not aligned with the grasp line.
    """
    along = np.abs(r_wi0.T @ X)
    if np.max(along) < 1.0 - 1e-9:
        raise PlanningError(
            f"the flip turns the {item.name} about its grasp line, which must be one of its "
            f"principal axes (it is {np.round(r_wi0.T @ X, 3).tolist()} in the item frame)",
            limit="flip axis",
        )


def tumble_path(
    item: Item,
    r_wi0: NDArray[np.float64],
    centre0: NDArray[np.float64],
    support_height: float,
    *,
    angle: float = np.pi,
    duration: float = 3.0,
    dt: float = 0.1,
) -> TumblePath:
    """The item's no-slip motion while it turns by ``angle`` about world x on the support.

    Args:
        item: the item; r_wi0: its item-to-world rotation at the start.
        centre0: its centre at the start, resting on the support [m].
        support_height: world z of the support [m].
        angle: the turn [rad] (positive: the item tips over toward -y).
        duration: time for the whole turn [s]; dt: knot spacing [s].

    Raises:
        InputError: non-positive duration or dt, or a zero angle.
        PlanningError: the grasp line is not a principal axis of the item.
    """
    if duration <= 0 or dt <= 0 or not np.isfinite(angle) or abs(angle) < 1e-9:
        raise InputError(
            f"need duration, dt > 0 and a non-zero angle, got {duration}, {dt}, {angle}"
        )
    check_flip_axis(item, r_wi0)
    # stages end where a face lies flat: at each quarter turn where h has a kink
    ends = []
    for quarter in np.arange(0.5 * np.pi, abs(angle), 0.5 * np.pi):
        at = float(np.sign(angle) * quarter)
        left, right, _ = _slopes(item, r_wi0, at, at, at)
        if abs(right - left) > 1e-6:
            ends.append(at)
    ends.append(float(angle))
    times, theta, rate, spin = [0.0], [0.0], [0.0], [0.0]
    start_angle, start_time = 0.0, 0.0
    for end in ends:
        span = end - start_angle
        length = duration * abs(span) / abs(angle)
        n = max(2, round(length / dt))
        tau = np.arange(1, n + 1) / n
        times += list(start_time + tau * length)
        progress, progress_rate, progress_spin = min_jerk(tau, length)
        theta += list(start_angle + span * progress)
        rate += list(span * progress_rate)
        spin += list(span * progress_spin)
        start_angle, start_time = end, start_time + length
    theta, rate, spin = (np.array(v) for v in (theta, rate, spin))
    rotation, centre, velocity, acceleration, support = [], [], [], [], []
    y0 = float(centre0[1])
    bounds = [0.0, *ends]
    rolled, before = 0.0, 0.0  # the arc rolled so far [m], integrated knot to knot
    for th, w, a in zip(theta, rate, spin, strict=True):
        h = depth(item, r_wi0, th)
        stage = next(j for j in range(len(ends)) if abs(th) <= abs(bounds[j + 1]) + 1e-12)
        left, right, curvature = _slopes(item, r_wi0, th, bounds[stage], bounds[stage + 1])
        slope = left if w == 0 else 0.5 * (left + right)
        breaks = [b for b in ends[:-1] if min(before, th) < b < max(before, th)]
        rolled += quad(lambda phi: depth(item, r_wi0, phi), before, th, points=breaks or None,
                       epsabs=1e-13, epsrel=1e-12, limit=200)[0]  # fmt: skip
        before = th
        p = np.array([centre0[0], y0 - rolled, support_height + h])
        rotation.append(Rotation.from_rotvec(th * X).as_matrix() @ r_wi0)
        centre.append(p)
        velocity.append([0.0, -w * h, w * slope])
        acceleration.append([0.0, -a * h - w**2 * slope, curvature * w**2 + slope * a])
        support.append([p + [0.0, -left, -h], p + [0.0, -right, -h]])
    return TumblePath(
        times=np.array(times),
        theta=theta,
        rate=rate,
        spin=spin,
        rotation=np.array(rotation),
        centre=np.array(centre),
        velocity=np.array(velocity),
        acceleration=np.array(acceleration),
        support=np.array(support),
        stages=tuple(ends),
    )
