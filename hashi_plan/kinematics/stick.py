r"""Exact closed-form kinematics of one stick, vectorised over points.

Frame: the stick's pivot frame at zero travel (origin at the pivot centre, z toward the tip).
Joints: ``q = (d, theta_p, theta_y)`` = (platform travel [m], pitch horn angle [rad], yaw horn
angle [rad]), stacked on the last axis of an array. The tip is

.. math::  p = d\,e_z + l_c\, u,\qquad \lVert u \rVert = 1,

where the stick direction :math:`u` satisfies the two horn loops (see :mod:`.horn`).

**Inverse**: :math:`u_z = \sqrt{l_c^2 - p_x^2 - p_y^2}/l_c` (the tip is below the pivot),
:math:`u_{xy} = p_{xy}/l_c`, :math:`d = p_z - l_c u_z`, then each horn angle in closed form. No
spherical angles, so the home pose :math:`p = (0, 0, l_c)` is an ordinary point.

**Forward**: each horn angle gives a plane :math:`n_j\cdot u = k_j`; with
:math:`m = n_p \times n_y`, :math:`u = \alpha n_p + \beta n_y + \gamma m` where
:math:`(\alpha, \beta)` solve the 2x2 Gram system and
:math:`\gamma = \tau\sqrt{(1 - \lVert u_0\rVert^2)/\lVert m\rVert^2}`. The sign
:math:`\tau` is the branch containing home; the branches meet only where
:math:`\lVert u_0 \rVert = 1`, which is refused as a linkage-geometry limit.

**Jacobian**: differentiating :math:`n_j(\theta_j)\cdot u = k_j(\theta_j)` and
:math:`u\cdot u = 1` gives :math:`M\,\dot u = -(\kappa_p \dot\theta_p, \kappa_y \dot\theta_y, 0)`
with rows :math:`M = [n_p; n_y; u]` and :math:`\kappa_j = h_j'\cdot(h_j - b_j)/l_{b,j}`, so
:math:`\partial u/\partial\theta_p = -\kappa_p (n_y\times u)/\det M` and
:math:`\partial u/\partial\theta_y = -\kappa_y (u\times n_p)/\det M`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hashi_plan.errors import (
    InputError,
    LimitError,
    LinkageGeometryError,
    ReachError,
    ServoLimitError,
    TravelLimitError,
)
from hashi_plan.kinematics.horn import Horn

#: Values within this distance of a limit [m or rad] count as on it (round-off, not a clip).
LIMIT_TOL = 1e-12
JOINT_NAMES = ("platform", "pitch", "yaw")
POINT_NAMES = (
    "pivot",
    "pitch_axis_point",
    "yaw_axis_point",
    "pitch_horn_end",
    "yaw_horn_end",
    "pitch_backend",
    "yaw_backend",
    "tip",
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StickKinematics:
    """Closed-form kinematics of one stick.

    Attributes:
        stick_length: l_c, pivot centre to tip [m].
        travel_limits: platform travel range (lower, upper) [m].
        pitch: the pitch horn loop.
        yaw: the yaw horn loop.
        branch: sign of :math:`u\\cdot(n_p\\times n_y)` on the physical assembly branch.
    """

    stick_length: float
    travel_limits: tuple[float, float]
    pitch: Horn
    yaw: Horn
    branch: int

    # ------------------------------------------------------------------ inverse
    @overload
    def ik(self, tip: ArrayLike, *, unreachable: Literal["raise"] = "raise") -> FloatArray: ...
    @overload
    def ik(
        self, tip: ArrayLike, *, unreachable: Literal["mask"]
    ) -> tuple[FloatArray, NDArray[np.bool_]]: ...

    def ik(
        self, tip: ArrayLike, *, unreachable: Literal["raise", "mask"] = "raise"
    ) -> FloatArray | tuple[FloatArray, NDArray[np.bool_]]:
        """Tip position(s) -> joints (travel, pitch, yaw).

        Args:
            tip: tip position(s) in the pivot frame at zero travel, shape ``(..., 3)`` [m].
            unreachable: ``"raise"`` raises on the first unreachable point; ``"mask"`` returns
                ``(joints, reachable)`` where ``joints`` holds only the reachable rows, in order,
                so that ``joints`` matches ``tip[reachable]``.

        Returns:
            Joints of shape ``(..., 3)`` ([m], [rad], [rad]), or the pair described above.

        Raises:
            InputError: wrong shape or a non-finite value.
            ReachError, TravelLimitError, LinkageGeometryError, ServoLimitError: a point is not
                reachable; the error names the limit, the value and the row.
        """
        if unreachable not in ("raise", "mask"):
            raise InputError(f"unreachable must be 'raise' or 'mask', got {unreachable!r}")
        q, checks = self._ik_rows(_as_points(tip, "tip"))
        return _apply_checks(q, checks, unreachable)

    def ik_verdicts(self, tip: ArrayLike) -> tuple[FloatArray, NDArray[np.object_]]:
        """Tip positions ``(..., 3)`` -> joints of every row (meaningless where unreachable)
        and, per row, the error :meth:`ik` would raise for that point alone (the class of
        the first limit it breaks, in :meth:`ik`'s order), or ``None`` where it is
        reachable: what a vectorised caller needs to name each row's limit.

        Raises:
            InputError: wrong shape or a non-finite value.
        """
        q, checks = self._ik_rows(_as_points(tip, "tip"))
        failed = np.full(q.shape[:-1], None, dtype=object)
        for check in reversed(checks):  # the first failing check, in ik's order, is left
            bad = ~np.broadcast_to(check.ok, failed.shape)
            failed[bad] = check.error
        return q, failed

    def _ik_rows(self, p: FloatArray) -> tuple[FloatArray, list[_Check]]:
        """The closed-form IK of every row, unchecked, and the checks in the order
        :meth:`ik` reports them."""
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        lc = self.stick_length
        radial = lc * lc - (x * x + y * y)
        uz = np.sqrt(np.maximum(radial, 0.0)) / lc
        ux, uy = x / lc, y / lc
        travel = z - lc * uz
        theta_p, margin_p = self.pitch.angle(ux, uy, uz)
        theta_y, margin_y = self.yaw.angle(ux, uy, uz)
        radius = np.hypot(x, y)
        travel_check, *servo_checks = self._joint_checks(travel, theta_p, theta_y)
        reach = _Check(
            ReachError,
            "stick reach (tip distance from the pivot axis)",
            value=radius,
            lower=0.0,
            upper=lc,
            unit="m",
            ok=radial > 0.0,
        )
        linkages = [
            _Check(
                LinkageGeometryError,
                f"{horn.name} linkage geometry (circle-intersection margin)",
                value=margin,
                lower=0.0,
                upper=None,
                unit="m^2",
                ok=margin >= 0.0,
            )
            for horn, margin in ((self.pitch, margin_p), (self.yaw, margin_y))
        ]
        # Order matters for the message: a horn angle means nothing where its loop cannot close.
        checks = [reach, travel_check, *linkages, *servo_checks]
        return np.stack([travel, theta_p, theta_y], axis=-1), checks

    def reachable(self, tip: ArrayLike) -> NDArray[np.bool_]:
        """Boolean mask of the tip positions ``(..., 3)`` [m] that :meth:`ik` accepts."""
        return self.ik(tip, unreachable="mask")[1]

    # ------------------------------------------------------------------ forward
    def direction(self, joints: ArrayLike, *, check: bool = True) -> FloatArray:
        """Unit stick direction ``u`` (pivot toward tip) for joints ``(..., 3)``."""
        q = _as_points(joints, "joints")
        if check:
            _apply_checks(q, self._joint_checks(q[..., 0], q[..., 1], q[..., 2]), "raise")
        u, margin = self._direction(q[..., 1], q[..., 2])
        if check:
            assembly = _Check(
                LinkageGeometryError,
                "linkage assembly (1 - |u0|^2)",
                value=margin,
                lower=0.0,
                upper=None,
                unit="1",
                ok=margin > 0.0,
            )
            _apply_checks(q, [assembly], "raise")
        return u

    def fk(self, joints: ArrayLike) -> FloatArray:
        """Joints ``(..., 3)`` (travel [m], pitch [rad], yaw [rad]) -> tip ``(..., 3)`` [m].

        Raises:
            InputError: wrong shape or a non-finite value.
            TravelLimitError, ServoLimitError: a joint value is beyond its limit.
            LinkageGeometryError: the horn angles admit no assembly of the loops.
        """
        q = _as_points(joints, "joints")
        u = self.direction(q)
        tip = self.stick_length * u
        tip[..., 2] += q[..., 0]
        return tip

    def _direction(self, theta_p: FloatArray, theta_y: FloatArray) -> tuple[FloatArray, FloatArray]:
        (px, py, pz), kp = self.pitch.plane(theta_p)
        (yx, yy, yz), ky = self.yaw.plane(theta_y)
        a11 = px * px + py * py + pz * pz
        a22 = yx * yx + yy * yy + yz * yz
        a12 = px * yx + py * yy + pz * yz
        det = a11 * a22 - a12 * a12  # = |n_p x n_y|^2
        alpha = (kp * a22 - ky * a12) / det
        beta = (ky * a11 - kp * a12) / det
        margin = 1.0 - (alpha * kp + beta * ky)  # 1 - |u0|^2
        gamma = self.branch * np.sqrt(np.maximum(margin, 0.0) / det)
        mx, my, mz = py * yz - pz * yy, pz * yx - px * yz, px * yy - py * yx
        u = np.stack(
            [
                alpha * px + beta * yx + gamma * mx,
                alpha * py + beta * yy + gamma * my,
                alpha * pz + beta * yz + gamma * mz,
            ],
            axis=-1,
        )
        return u, margin

    # ------------------------------------------------------------------ Jacobians
    def jacobian(self, joints: ArrayLike) -> FloatArray:
        """Tip Jacobian :math:`\\partial p / \\partial q`, shape ``(..., 3, 3)`` [m/m, m/rad].

        Column j is the tip velocity per unit rate of joint j (travel, pitch, yaw).
        """
        q = _as_points(joints, "joints")
        u = self.direction(q)
        columns = [np.zeros_like(u)]
        columns[0][..., 2] = 1.0
        n = {}
        kappa = {}
        for horn, theta in ((self.pitch, q[..., 1]), (self.yaw, q[..., 2])):
            h = np.stack(horn.end(theta), axis=-1)
            rate = np.stack(horn.end_rate(theta), axis=-1)
            n[horn.name] = h
            kappa[horn.name] = np.einsum("...i,...i->...", rate, h + horn.lever * u) / horn.lever
        det_m = np.einsum("...i,...i->...", n["pitch"], np.cross(n["yaw"], u))
        du_dp = -kappa["pitch"][..., None] * np.cross(n["yaw"], u) / det_m[..., None]
        du_dy = -kappa["yaw"][..., None] * np.cross(u, n["pitch"]) / det_m[..., None]
        columns += [self.stick_length * du_dp, self.stick_length * du_dy]
        return np.stack(columns, axis=-1)

    def ik_jacobian(self, tip: ArrayLike) -> FloatArray:
        """Joint Jacobian :math:`\\partial q / \\partial p` at ``ik(tip)``, shape ``(..., 3, 3)``.

        The inverse of :meth:`jacobian`, by the cross-product formula of a 3x3 inverse.
        """
        j = self.jacobian(self.ik(tip))
        c0, c1, c2 = j[..., :, 0], j[..., :, 1], j[..., :, 2]
        rows = np.stack([np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)], axis=-2)
        det = np.einsum("...i,...i->...", c0, rows[..., 0, :])
        return rows / det[..., None, None]

    # ------------------------------------------------------------------ points
    def points(self, joints: ArrayLike) -> dict[str, FloatArray]:
        """Named mechanism points in the pivot frame at zero travel, each ``(..., 3)`` [m].

        Keys are :data:`POINT_NAMES`. Everything on the platform moves with the travel ``d``.
        """
        q = _as_points(joints, "joints")
        u = self.direction(q)
        lift = np.zeros_like(u)
        lift[..., 2] = q[..., 0]
        out = {"pivot": lift.copy()}
        for horn, theta in ((self.pitch, q[..., 1]), (self.yaw, q[..., 2])):
            out[f"{horn.name}_axis_point"] = lift + np.asarray(horn.axis_point)
            out[f"{horn.name}_horn_end"] = lift + np.stack(horn.end(theta), axis=-1)
            out[f"{horn.name}_backend"] = lift - horn.lever * u
        out["tip"] = lift + self.stick_length * u
        return {name: out[name] for name in POINT_NAMES}

    # ------------------------------------------------------------------ limits
    def _joint_checks(
        self, travel: FloatArray, theta_p: FloatArray, theta_y: FloatArray
    ) -> list[_Check]:
        lo, hi = self.travel_limits
        checks = [
            _Check(
                TravelLimitError, "platform travel", travel, lo, hi, "m", _within(travel, lo, hi)
            )
        ]
        for horn, theta in ((self.pitch, theta_p), (self.yaw, theta_y)):
            lo, hi = horn.limits
            checks.append(
                _Check(
                    ServoLimitError,
                    f"{horn.name} servo range",
                    theta,
                    lo,
                    hi,
                    "rad",
                    _within(theta, lo, hi),
                )
            )
        return checks


class _Check(NamedTuple):
    """One limit test over all rows: which error, its name, the values, bounds, unit, pass mask."""

    error: type[LimitError]
    limit: str
    value: FloatArray
    lower: float | None
    upper: float | None
    unit: str
    ok: NDArray[np.bool_]


def _within(value: FloatArray, lo: float, hi: float) -> NDArray[np.bool_]:
    return (value >= lo - LIMIT_TOL) & (value <= hi + LIMIT_TOL)


def _as_points(values: ArrayLike, name: str) -> FloatArray:
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be numeric, got {values!r}") from err
    if array.shape[-1:] != (3,):
        raise InputError(f"{name} must have shape (..., 3), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} must be finite; got NaN or inf")
    if np.any(np.abs(array) > _FARTHEST):
        worst = float(np.max(np.abs(array)))
        raise InputError(f"{name} must lie within {_FARTHEST:g} (m or rad) of zero; got {worst:g}")
    return array


#: The largest coordinate a tip [m] or a joint [m, rad] may have: far beyond any HASHI's reach
#: and range, small enough that squaring it cannot overflow (1e200 m did, with warnings).
_FARTHEST = 1e3


def _apply_checks(
    q: FloatArray, checks: list[_Check], unreachable: str
) -> FloatArray | tuple[FloatArray, NDArray[np.bool_]]:
    """Raise for (or mask out) rows failing any check, in the order of ``checks``."""
    ok = np.ones(q.shape[:-1], dtype=bool)
    for check in checks:
        ok &= check.ok
    if unreachable == "mask":
        return q[ok], ok
    if np.all(ok):
        return q
    for check in checks:
        bad = ~np.broadcast_to(check.ok, ok.shape).ravel()
        if np.any(bad):
            rows = np.flatnonzero(bad)
            value = np.broadcast_to(check.value, ok.shape).ravel()[rows[0]]
            raise _error(check, float(value), q, rows)
    raise AssertionError("unreachable: a check failed but none reported")  # pragma: no cover


def _error(check: _Check, value: float, q: FloatArray, rows: NDArray[np.intp]) -> LimitError:
    lo, hi, unit = check.lower, check.upper, check.unit
    detail = ""
    if unit == "rad" and lo is not None and hi is not None:
        detail = (
            f"{np.degrees(value):.3f} deg, range [{np.degrees(lo):.3f}, {np.degrees(hi):.3f}] deg"
        )
    elif unit == "m" and lo is not None and hi is not None:
        detail = f"{value * 1e3:.3f} mm, range [{lo * 1e3:.3f}, {hi * 1e3:.3f}] mm"
    index = None if q.ndim == 1 else int(rows[0])
    return check.error(
        check.limit, value, lo, hi, unit, index=index, count=rows.size, detail=detail
    )
