"""The plan re-check's own geometry: the least distance between two segments."""

from __future__ import annotations

import numpy as np

from hashi_plan.plan.check import segment_distance


def test_segment_distance_is_the_least_over_both_segments():
    """Against the least distance over 401 x 401 points of each pair of segments: never
    above it, and below it by no more than the sampling allows; parallel pairs included."""
    rng = np.random.default_rng(7)
    count = 200
    p0, p1, q0, q1 = (rng.normal(size=(count, 3)) for _ in range(4))
    q1[:50] = q0[:50] + (p1[:50] - p0[:50]) * rng.uniform(0.2, 2.0, (50, 1))  # parallel
    q0[50:100] = p0[50:100] + 0.3 * (p1[50:100] - p0[50:100])  # touching: distance 0
    s = np.linspace(0.0, 1.0, 401)[:, None]
    distance = segment_distance(p0, p1, q0, q1)
    for k in range(count):
        a = p0[k] + s * (p1[k] - p0[k])
        b = q0[k] + s * (q1[k] - q0[k])
        sampled = np.min(np.linalg.norm(a[:, None] - b[None], axis=2))
        step = (np.linalg.norm(p1[k] - p0[k]) + np.linalg.norm(q1[k] - q0[k])) / 400
        assert distance[k] <= sampled + 1e-12
        assert sampled - distance[k] <= step
    np.testing.assert_allclose(distance[50:100], 0.0, atol=1e-12)
