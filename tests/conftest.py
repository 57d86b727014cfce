"""Shared fixtures: the loaded robot of each profile (loading compiles both models once)."""

from __future__ import annotations

import contextlib
import os
import selectors
import signal
import subprocess

import numpy as np
import pytest

import hashi_plan
from hashi_plan.robot.calibration import Calibration, StickCalibration

# The two xdist workers (and the notebooks' kernels) share two cores, so each gets one BLAS
# thread. Set here, before the workers start, it reaches them before they load OpenBLAS. With
# its default two threads, IPOPT's linear algebra in a transport grasp used 3.5 s of CPU for
# 1.8 s of wall time, the same wall time as one thread: the second thread only competes with
# the other worker.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")


#: A calibration of both sticks of the as-built profile, offsets of the size a fit finds
#: (horns and linkages off by tenths of a millimetre, zeros by ticks, the lead by 0.6 %).
CALIBRATION = Calibration(
    "as_built",
    {
        0: StickCalibration(
            linear_zero=0.0,
            pitch_zero=12.5,
            yaw_zero=-8.25,
            lead_scale=1.006,
            pitch_horn_length=28.4e-3,
            yaw_horn_length=35.7e-3,
            pitch_linkage_length=32.8e-3,
            yaw_linkage_length=32.2e-3,
        ),
        1: StickCalibration(
            linear_zero=-20.0,
            pitch_zero=-5.0,
            yaw_zero=15.0,
            lead_scale=0.995,
            pitch_horn_length=27.7e-3,
            yaw_horn_length=36.2e-3,
            pitch_linkage_length=32.3e-3,
            yaw_linkage_length=32.9e-3,
        ),
    },
)


@pytest.fixture(scope="session", params=["paper", "as_built", "calibrated"])
def robot(request: pytest.FixtureRequest) -> hashi_plan.Robot:
    """The robot of each shipped profile, and the as-built one with :data:`CALIBRATION`."""
    if request.param == "calibrated":
        return hashi_plan.load_robot("as_built", calibration=CALIBRATION)
    return hashi_plan.load_robot(request.param)


@pytest.fixture(scope="session")
def paper_robot() -> hashi_plan.Robot:
    """The robot of the default (paper) profile."""
    return hashi_plan.load_robot()


def reachable_samples(robot: hashi_plan.Robot, stick: int, n: int, seed: int) -> np.ndarray:
    """``n`` reachable tips of one stick, drawn uniformly in the paper's validation box."""
    rng = np.random.default_rng(seed)
    lc, travel = robot.geometry.stick_length, robot.geometry.platform_travel
    out = np.empty((0, 3))
    while len(out) < n:
        tips = rng.uniform([-0.045, -0.045, lc], [0.045, 0.045, lc + travel], size=(2 * n, 3))
        out = np.vstack([out, tips[robot.sticks[stick].reachable(tips)]])
    return out[:n]


#: The latency allowance [s] of every test on the emulator (DynamixelOptions.latency, run
#: --latency): its servos answer from a thread, which a loaded host schedules late. Beside
#: two busy processes and another suite on two cores, three answers in a row came later than
#: 200 ms; a slow USB path would get the same.
EMULATOR_LATENCY = 0.25
EMULATOR_LATENCY_MS = f"{EMULATOR_LATENCY * 1e3:g}"
#: How long the emulator's tests let the servos take to reach a stream's start [s]: on the
#: virtual clock they move per transaction, and a loaded host runs those slowly (beside
#: another suite and two busy processes the default 5 s ran out once, in the fault matrix).
EMULATOR_START_TIMEOUT = 60.0


def interruptible(command: list[str], **kwargs) -> subprocess.Popen:
    """``subprocess.Popen(command)`` with SIGINT at its default, as from a terminal: a suite
    started in the background by a non-interactive shell (as ``.ci/run &`` is) ignores
    SIGINT, and a child inherits that, so Ctrl-C would not reach it."""
    return subprocess.Popen(
        command, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kwargs
    )


@contextlib.contextmanager
def emulator_process(*flags: str):
    """``hashi-plan emulator FLAGS`` in its own process, until the block ends (then Ctrl-C):
    yields ``(lines it printed, servo bus port)`` once it printed its ports."""
    process = interruptible(["hashi-plan", "emulator", *flags], stdout=subprocess.PIPE)
    try:
        printed = b""  # read from the pipe itself: a buffered readline would hide lines
        with selectors.DefaultSelector() as selector:
            selector.register(process.stdout, selectors.EVENT_READ)
            while b"\ntry:" not in printed:
                assert selector.select(timeout=30.0), f"the emulator printed only {printed!r}"
                chunk = os.read(process.stdout.fileno(), 4096)
                assert chunk, f"the emulator stopped after {printed!r}"
                printed += chunk
        lines = printed.decode().splitlines()
        yield lines, next(line.split()[-1] for line in lines if line.startswith("servo bus:"))
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=30)
