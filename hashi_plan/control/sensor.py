"""The F/T sensors as the controller would read them: sampled at 1 kHz, with noise, quantised
to the 10-bit converter over the measuring range, saturating beyond it.

``hardware-facts.md``: +-25 N and +-125 mN m per axis, 10 bits, 1 kHz. The noise is an
assumption (no figure is published): :data:`NOISE_COUNTS` counts, Gaussian, per axis and
sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hashi_plan.robot.limits import SENSOR_FORCE_LIMIT, SENSOR_TORQUE_LIMIT

#: The converter's counts over the whole range, -range to +range.
COUNTS = 2**10
#: The sensor's sample rate [Hz].
RATE = 1000.0
#: Noise per axis and sample, in counts of the converter (an assumption).
NOISE_COUNTS = 0.5


@dataclass(frozen=True)
class SensorModel:
    """The measuring chain of one 6-axis sensor.

    Attributes:
        force_range, torque_range: the measuring range per axis [N, N m].
        rate: samples per second [Hz].
        noise: Gaussian noise per axis and sample [counts].
    """

    force_range: float = SENSOR_FORCE_LIMIT
    torque_range: float = SENSOR_TORQUE_LIMIT
    rate: float = RATE
    noise: float = NOISE_COUNTS

    @property
    def resolution(self) -> NDArray[np.float64]:
        """One count per axis (force then torque) [N, N m]."""
        return np.repeat([self.force_range, self.torque_range], 3) * 2.0 / COUNTS

    @property
    def ranges(self) -> NDArray[np.float64]:
        """The range per axis [N, N m]."""
        return np.repeat([self.force_range, self.torque_range], 3)

    def read(
        self,
        times: NDArray[np.float64],
        wrenches: NDArray[np.float64],
        seed: int | np.random.Generator,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """What the sensor reports of true ``wrenches`` ``(T, 6)`` at ``times`` [s]: its
        sample times ``(S,)`` (the first simulation step of each sample period) and readings
        ``(S, 6)``, noisy, whole counts, and at most the range (a saturated converter reads
        its last count). ``seed`` seeds the noise, or is the generator to draw it from."""
        samples = np.floor(np.asarray(times) * self.rate + 1e-9)
        first = np.flatnonzero(np.diff(samples, prepend=samples[0] - 1.0) > 0.0)
        count = self.resolution
        rng = np.random.default_rng(seed)
        noisy = wrenches[first] / count + rng.normal(0.0, self.noise, (len(first), 6))
        counts = np.clip(np.round(noisy), -COUNTS // 2, COUNTS // 2 - 1)
        return np.asarray(times)[first], counts * count

    def over_range(self, wrenches: NDArray[np.float64]) -> bool:
        """Whether any true reading ``(..., 6)`` lies beyond the measuring range."""
        return bool(np.any(np.abs(wrenches) > self.ranges))
