"""Where the controller's F/T readings come from: the :class:`ForceTorqueSource` interface,
and the two sources there are without hardware.

- :class:`RecordedSource`: readings recorded before, as time series (a simulation's, through
  the sensor chain of :class:`~hashi_plan.control.sensor.SensorModel`, or an execution log's),
  served as a live sensor would serve them: at each read, the latest sample taken by then.
- :func:`~hashi_plan.execute.log.replay_log`: a ``hashi-log/1`` execution log's readings as
  such a source.
- :class:`SimulatedSource`: the simulation's, its true wrenches through the sensor chain.

**What a hardware driver must provide.** The HASHI backend's sensors are Resense HEX12s; their
protocol is not published, so no driver is guessed here. A driver is a class with the
:class:`ForceTorqueSource` methods: ``read(now)`` returns the time its newest complete sample
of both sensors was taken (on the same clock as ``now``: the stream's, seconds since its
first sample) and the two readings ``(2, 6)`` in the plan's convention (the load on the stick below
the sensor, force then torque, in the sensor's frame, the plan file's ``sensor`` frame)
[N, N m], after the sensor's own calibration and zeroing; ``samples(since, now)`` returns every
sample taken in ``[since, now)`` (a driver buffers the 1 kHz samples between the loop's 100 Hz
reads; the loop averages them, as the real sensors' readings are filtered); both raise
:class:`~hashi_plan.errors.SensorError` when a sensor has given no new sample for longer than
``timeout`` (the loop then stops the motion as for a servo fault); and ``close()`` releases
the port.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from hashi_plan.control.sensor import SensorModel
from hashi_plan.errors import InputError, SensorError

FloatArray = NDArray[np.float64]

#: How long a source may give no new sample before it counts as silent [s]: ten periods of
#: the sensors' 1 kHz.
TIMEOUT = 0.01


class ForceTorqueSource(Protocol):
    """Both sticks' F/T sensors, as the controller reads them."""

    def read(self, now: float) -> tuple[float, FloatArray]:
        """The newest sample by ``now`` [s]: its time [s] and the readings ``(2, 6)``
        [N, N m].

        Raises:
            SensorError: no new sample for longer than the source's timeout.
        """
        ...

    def samples(self, since: float, now: float) -> tuple[FloatArray, FloatArray]:
        """Every sample taken in ``[since, now)`` [s]: their times ``(S,)`` and readings
        ``(S, 2, 6)`` (``S`` may be 0 when no sample fell in so short a window).

        Raises:
            SensorError: no new sample for longer than the source's timeout.
        """
        ...

    def close(self) -> None:
        """Release the sensors."""
        ...


class RecordedSource:
    """Readings recorded before, served as a live sensor serves them.

    Args:
        times: the samples' times [s], increasing, ``(S,)``.
        readings: both sensors' readings per sample ``(S, 2, 6)`` [N, N m].
        timeout: how long past its last sample the source still answers [s] (a recording
            that ends is a sensor that stops).

    Raises:
        InputError: shapes that do not match, times that do not increase, non-finite values.
    """

    def __init__(self, times: FloatArray, readings: FloatArray, timeout: float = TIMEOUT) -> None:
        times, readings = np.asarray(times, dtype=float), np.asarray(readings, dtype=float)
        if times.ndim != 1 or readings.shape != (len(times), 2, 6) or len(times) == 0:
            raise InputError(
                f"a recording needs times (S,) and readings (S, 2, 6), got {times.shape} and "
                f"{readings.shape}"
            )
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(readings))):
            raise InputError("a recording's times and readings must be finite")
        if np.any(np.diff(times) <= 0.0):
            raise InputError("a recording's times must increase")
        if not (np.isfinite(timeout) and timeout > 0.0):
            raise InputError(f"timeout must be a positive number of seconds, got {timeout!r}")
        self.times, self.readings, self.timeout = times, readings, timeout

    def read(self, now: float) -> tuple[float, FloatArray]:
        """The latest sample taken by ``now``."""
        index = int(np.searchsorted(self.times, now, side="right")) - 1
        if index < 0:
            raise SensorError(
                f"no F/T sample yet at t = {now:.4f} s (the first at {self.times[0]:.4f} s)"
            )
        if now - self.times[index] > self.timeout:
            raise SensorError(
                f"the F/T sensors gave no sample for {(now - self.times[index]) * 1e3:.1f} ms "
                f"(since t = {self.times[index]:.4f} s; at most {self.timeout * 1e3:g} ms)"
            )
        return float(self.times[index]), self.readings[index].copy()

    def samples(self, since: float, now: float) -> tuple[FloatArray, FloatArray]:
        """The samples taken in ``[since, now)``."""
        self.read(now)  # the newest must be recent enough
        first, end = np.searchsorted(self.times, [since, now], side="left")
        return self.times[first:end].copy(), self.readings[first:end].copy()

    def close(self) -> None:
        """Nothing to release."""


class SimulatedSource:
    """The simulation's sensors: each bus period's true wrenches, as the simulation recorded
    them, fed in and read out through the sensor chain (:class:`SensorModel`: 1 kHz, noise,
    whole counts, saturation), one noise stream per run.

    Args:
        sensor: the measuring chain of each sensor.
        seed: the noise's seed.
    """

    def __init__(self, sensor: SensorModel, seed: int) -> None:
        self.sensor = sensor
        self.rng = np.random.default_rng(seed)
        self.times = np.zeros(0)
        self.readings = np.zeros((0, 2, 6))

    def feed(self, times: FloatArray, wrenches: FloatArray) -> None:
        """What the simulation recorded over the last period: step times ``(T,)`` [s] and
        true wrenches ``(T, 2, 6)`` [N, N m]; replaces the samples fed before."""
        sampled = [self.sensor.read(times, wrenches[:, k], self.rng) for k in (0, 1)]
        self.times = sampled[0][0]
        self.readings = np.stack([sampled[0][1], sampled[1][1]], axis=1)

    def read(self, now: float) -> tuple[float, FloatArray]:
        """The newest sample fed (the simulation never falls silent)."""
        if len(self.times) == 0:
            raise SensorError(f"no F/T sample yet at t = {now:.4f} s")
        return float(self.times[-1]), self.readings[-1].copy()

    def samples(self, since: float, now: float) -> tuple[FloatArray, FloatArray]:
        """The samples fed that were taken in ``[since, now)``."""
        keep = (self.times >= since) & (self.times < now)
        return self.times[keep], self.readings[keep]

    def close(self) -> None:
        """Nothing to release."""
