"""The F/T sources: a recording served as a live sensor serves it, a sensor that stops, and
an execution log replayed."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from hashi_plan.control import RecordedSource
from hashi_plan.errors import InputError, SensorError
from hashi_plan.execute.log import load_log, replay_log


def _recording(n: int = 50) -> tuple[np.ndarray, np.ndarray]:
    times = 0.1 + np.arange(n) * 1e-3
    readings = np.arange(n * 12, dtype=float).reshape(n, 2, 6)
    return times, readings


def test_a_read_gives_the_newest_sample_taken_by_then():
    times, readings = _recording()
    source = RecordedSource(times, readings)
    # (the sample, how long after it the read comes [s]): the sample's, until the next
    for sample, later in ((0, 0.0), (0, 5e-4), (1, 0.0), (23, 4e-4), (49, 0.0)):
        stamp, reading = source.read(times[sample] + later)
        assert stamp == times[sample]
        np.testing.assert_array_equal(reading, readings[sample])
    reading[:] = -1.0  # a copy: the recording is not changed by its reader
    assert source.read(times[49])[1][0, 0] == readings[49, 0, 0]


def test_a_sensor_that_stops_is_a_sensor_error_naming_how_long():
    times, readings = _recording()
    source = RecordedSource(times, readings, timeout=0.01)
    source.read(times[-1] + 0.0099)
    with pytest.raises(SensorError, match=r"no sample for 10\.5 ms .* at most 10 ms"):
        source.read(times[-1] + 0.0105)
    with pytest.raises(SensorError, match="no F/T sample yet"):
        source.read(0.05)


@pytest.mark.parametrize(
    ("times", "readings", "message"),
    [
        (np.zeros(3), np.zeros((3, 2, 5)), "readings"),
        (np.array([0.0, 0.0, 1.0]), np.zeros((3, 2, 6)), "increase"),
        (np.array([0.0, np.nan, 1.0]), np.zeros((3, 2, 6)), "finite"),
        (np.zeros(0), np.zeros((0, 2, 6)), "readings"),
    ],
)
def test_a_bad_recording_is_refused(times, readings, message):
    with pytest.raises(InputError, match=message):
        RecordedSource(times, readings)


@pytest.mark.slow
def test_a_simulated_runs_log_replays_its_readings(tmp_path):
    log_path = tmp_path / "run.json"
    result = subprocess.run(
        ["hashi-plan", "run", "grape_lift", "--log", str(log_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    log = load_log(log_path)
    source = replay_log(log_path)
    for sample in (0, len(log.t) // 2, len(log.t) - 1):
        stamp, reading = source.read(log.t[sample])
        assert stamp == log.t[sample]
        np.testing.assert_array_equal(reading, log.wrench[sample])
    with pytest.raises(SensorError):
        source.read(log.t[-1] + 1.0)
