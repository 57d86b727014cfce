"""The simulation backend's bookkeeping, against its step-by-step definition."""

from __future__ import annotations

import numpy as np

from hashi_plan.execute.sim import _rate_limited


def test_per_sample_rate_limit_equals_the_step_by_step_limit():
    rng = np.random.default_rng(7)
    samples, steps_per_sample = 30, 20
    targets = rng.normal(size=(samples, 2, 3))
    limits = rng.uniform(0.001, 0.2, size=(samples, 2, 3))
    sample = np.repeat(np.arange(samples), steps_per_sample)
    sample = np.r_[sample, np.full(7, samples - 1)]  # a ragged tail, as after the last sample
    start = rng.normal(size=(2, 3))

    fast = _rate_limited(targets, limits, sample, start)

    value, slow = start.copy(), []
    for k in sample:
        value = value + np.clip(targets[k] - value, -limits[k], limits[k])
        slow.append(value)
    np.testing.assert_allclose(fast, np.array(slow), rtol=0, atol=1e-12)
    # and the limit binds somewhere, so the test can tell a clip from no clip
    assert np.any(np.abs(np.diff(fast, axis=0)) > limits[sample[1:]] - 1e-12)
