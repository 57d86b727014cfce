"""Prescribed base motion: analytic derivatives against finite differences, the protocol."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hashi_plan.errors import InputError
from hashi_plan.primitives.core.motion import BaseMotion, Segment, min_jerk, protocol_segments

PIVOT = (0.0, 0.0, 0.23)


def _motion():
    segments = protocol_segments(0.25, translate=0.2, speed=0.2, cycles=1, rotate=True, pivot=PIVOT)
    return BaseMotion((0.1, -0.2, 0.3), tuple(map(tuple, np.diag([1.0, -1.0, -1.0]))), segments)


@pytest.mark.parametrize("t", [0.3, 0.77, 2.4, 3.9, 5.0, 6.1, 7.3, 8.8])
def test_derivatives_match_central_differences(t):
    motion, h = _motion(), 1e-5
    s, before, after = motion.sample(t), motion.sample(t - h), motion.sample(t + h)
    np.testing.assert_allclose(s.velocity, (after.position - before.position) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(
        s.acceleration, (after.velocity - before.velocity) / (2 * h), atol=1e-5
    )
    # body rates: R^T dR/dt = [omega]x
    d_rot = (after.rotation - before.rotation) / (2 * h)
    skew = s.rotation.T @ d_rot
    np.testing.assert_allclose([skew[2, 1], skew[0, 2], skew[1, 0]], s.omega, atol=1e-7)
    np.testing.assert_allclose(s.alpha, (after.omega - before.omega) / (2 * h), atol=1e-5)
    # a point fixed in the gripper: its acceleration by the rigid-body formula vs differences
    r = np.array([0.01, -0.02, 0.2])
    positions = [m.position + m.rotation @ r for m in (before, s, after)]
    numeric = (positions[2] - 2 * positions[1] + positions[0]) / h**2
    np.testing.assert_allclose(s.point_acceleration(r), numeric, atol=2e-4)


def test_rotation_keeps_the_pivot_in_place_and_turns_a_quarter():
    motion = _motion()
    starts = np.cumsum([0.0] + [seg.duration for seg in motion.segments])
    k = next(i for i, seg in enumerate(motion.segments) if seg.kind == "rotate")
    a, b = motion.sample(starts[k]), motion.sample(starts[k + 1] - 1e-12)
    pivot = np.array(PIVOT)
    np.testing.assert_allclose(
        a.position + a.rotation @ pivot, b.position + b.rotation @ pivot, atol=1e-9
    )
    angle = Rotation.from_matrix(a.rotation.T @ b.rotation).magnitude()
    assert angle == pytest.approx(np.pi / 2, abs=1e-9)


def test_protocol_legs_peak_at_the_commanded_speed_and_return():
    motion = _motion()
    starts = np.cumsum([0.0] + [seg.duration for seg in motion.segments])
    legs = [i for i, seg in enumerate(motion.segments) if seg.kind == "translate" and i > 0]
    assert len(legs) == 2
    for i in legs:
        times = np.linspace(starts[i], starts[i + 1], 2001)
        speeds = [np.linalg.norm(motion.sample(t).velocity) for t in times]
        assert max(speeds) == pytest.approx(0.2, rel=1e-6)
    lift = motion.sample(1.0).position - np.array(motion.start_position)
    np.testing.assert_allclose(lift, [0.0, 0.0, 0.25], atol=1e-12)
    end = motion.sample(motion.duration + 1.0)
    np.testing.assert_allclose(end.rotation, np.array(motion.start_rotation), atol=1e-9)


def test_bad_segments_are_refused():
    with pytest.raises(InputError, match="valid"):
        BaseMotion((0, 0, 0), tuple(map(tuple, np.eye(3))), (Segment("jump", 1.0),))
    with pytest.raises(InputError, match="positive"):
        BaseMotion((0, 0, 0), tuple(map(tuple, np.eye(3))), (Segment("hold", 0.0),))


def test_the_min_jerk_law_rests_at_both_ends_and_its_rates_are_its_derivatives():
    """One law for every prescribed motion: s(0) = 0, s(1) = 1 with zero rate and
    acceleration at both ends, its rates the central differences of s in time, and a peak
    rate of 15/8 of the mean at mid-course."""
    duration, h = 2.5, 1e-6
    t = np.linspace(0.05, 2.45, 49)
    s, ds, dds = min_jerk(t / duration, duration)
    s_plus, ds_plus, _ = min_jerk((t + h) / duration, duration)
    s_minus, ds_minus, _ = min_jerk((t - h) / duration, duration)
    np.testing.assert_allclose(ds, (s_plus - s_minus) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(dds, (ds_plus - ds_minus) / (2 * h), atol=1e-6)
    ends = min_jerk(np.array([0.0, 1.0]), duration)
    np.testing.assert_allclose(ends[0], [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(ends[1:], 0.0, atol=1e-15)
    assert min_jerk(0.5, duration)[1] == pytest.approx(15 / 8 / duration, rel=1e-12)
    assert np.all(np.diff(s) > 0) and np.max(ds) <= 15 / 8 / duration
