"""Every fault kind in every phase of a run, with both on_fault choices, on the emulator.

Phases: set-up (the pings and modes), homing (by the current), the move to the start, the
stream. Faults: ``silent``, ``crc`` and ``hardware`` stop the run naming the servo and the
phase; a ``lose`` (one lost answer) is repeated and the run completes; a ``stall`` stops it
where the servo is next asked to move. Nothing is streamed after a fault; ``release`` turns
torque off on every servo that still answers, ``hold`` leaves it on.
"""

from __future__ import annotations

import json
import subprocess

import pytest
from conftest import EMULATOR_LATENCY, EMULATOR_LATENCY_MS, EMULATOR_START_TIMEOUT, emulator_process

from hashi_plan.errors import BusError
from hashi_plan.execute import XC330Emulator, build_stream
from hashi_plan.execute.dynamixel import DynamixelOptions, execute_stream
from hashi_plan.execute.emulator import FAULTS
from hashi_plan.execute.homing import HomingOptions
from hashi_plan.items import load_item
from hashi_plan.primitives.grasp.solve import plan_grasp

pytestmark = pytest.mark.slow

STEP = 0.005  # the virtual clock's step per transaction [s]
PHASES = {
    # phase: (the servo faulted, when it arms, homed at power-up)
    "set-up": (3, None, True),
    "homing": (4, lambda e: e.servos[4].get("operating_mode") == 16, False),
    "moving to the start": (
        3,
        lambda e: all(s.get("torque_enable") for s in e.servos.values()),
        True,
    ),
    "streaming": (3, None, True),
}
STOPPING = ("silent", "crc", "hardware", "stall")


@pytest.fixture(scope="module")
def stream(paper_robot):
    return build_stream(paper_robot, plan_grasp(paper_robot, load_item("grape")))


def _run(paper_robot, stream, phase: str, fault: str, on_fault: str):
    """Run the stream with ``fault`` armed in ``phase``; (report or error, torque by ID,
    SYNC WRITEs the emulator got)."""
    servo, when, homed = PHASES[phase]
    layout = {s.id: s.model for s in paper_robot.servos.servos}
    # the stalled leadscrew's case ends by the homing timeout; the others must not meet it,
    # however slowly a loaded host runs the transactions that move the virtual clock
    timeout = 2.0 if fault == "stall" else 60.0
    homing = HomingOptions(method="none" if homed else "current", timeout=timeout)
    options = DynamixelOptions(
        baud=1_000_000,
        homing=homing,
        on_fault=on_fault,
        latency=EMULATOR_LATENCY,
        real_time=False,
        start_timeout=EMULATOR_START_TIMEOUT,
    )
    with XC330Emulator(layout, homed=homed, clock="virtual", step=STEP) as emulator:
        at = 10 if phase == "streaming" else 0
        emulator.inject(servo, fault, after_sync_writes=at, when=when)
        try:
            outcome = execute_stream(paper_robot, stream, emulator.port, options)
        except BusError as err:
            outcome = err
        emulator.drained()
        torque = {i: s.get("torque_enable") for i, s in emulator.servos.items()}
        return outcome, torque, emulator.sync_writes, servo


@pytest.mark.parametrize("on_fault", ["hold", "release"])
@pytest.mark.parametrize("fault", STOPPING)
@pytest.mark.parametrize("phase", list(PHASES))
def test_a_fault_stops_the_run_names_servo_and_phase_and_leaves_torque_as_asked(
    paper_robot, stream, phase, fault, on_fault
):
    if fault == "stall" and phase == "set-up":
        pytest.skip("a stall shows once the servo is asked to move: the next phase's case")
    outcome, torque, writes, servo = _run(paper_robot, stream, phase, fault, on_fault)
    if phase == "streaming":
        assert not outcome.completed and outcome.fault_phase == "streaming", outcome.fault
        assert outcome.fault_servo == servo
        assert writes == outcome.sent == outcome.fault_sample + 1
    else:
        assert isinstance(outcome, BusError), outcome
        assert outcome.phase == phase and outcome.servo == servo, str(outcome)
        left = "torque released" if on_fault == "release" else "torque held"
        assert str(outcome).endswith(f"[{phase}; {left}]")
        assert writes == 0  # nothing streamed
    deaf = {servo} if fault in ("silent", "crc") else set()
    others = {i: t for i, t in torque.items() if i not in deaf}
    if on_fault == "release":
        assert set(others.values()) == {0}, torque
    elif phase == "set-up":  # set up in ID order: those before the fault hold torque
        assert others == {i: int(i < servo) for i in others}, torque
    else:  # every servo set up holds (homing took the leadscrews' drive off, not torque)
        assert set(others.values()) == {1}, torque


@pytest.mark.parametrize("phase", list(PHASES))
def test_one_lost_answer_in_any_phase_is_repeated_and_the_run_completes(paper_robot, stream, phase):
    outcome, _, writes, _ = _run(paper_robot, stream, phase, "lose", "hold")
    assert not isinstance(outcome, BusError), str(outcome)
    assert outcome.completed and outcome.repeated >= 1
    assert writes == outcome.sent == len(stream.t)


def test_a_fault_in_set_up_is_a_run_with_its_log_on_the_command_line(tmp_path):
    """The CLI keeps the log of a run that stopped before its first sample, naming the
    servo and the phase, and exits 1."""
    with emulator_process("--homed", "--fault", "silent:3") as (_, port):
        log = tmp_path / "run.json"
        result = subprocess.run(
            ["hashi-plan", "run", "grape_lift", "--backend", "dynamixel", "--port", port,
             "--homing", "none", "--latency", EMULATOR_LATENCY_MS, "--log", str(log)],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    assert result.returncode == 1, result.stderr
    assert "servo 3 does not answer a ping" in result.stderr
    outcome = json.loads(log.read_text())["outcome"]
    assert outcome["fault_servo"] == 3 and outcome["fault_phase"] == "set-up"
    assert outcome["completed"] is False and outcome["fault_sample"] is None


def test_the_fault_matrix_covers_every_kind():
    assert set(STOPPING) | {"lose"} == set(FAULTS)
