"""The Dynamixel backend: the real dynamixel_sdk against the emulator on a pseudo-terminal."""

from __future__ import annotations

import _thread
import contextlib
import dataclasses
import json
import shutil
import threading
import time
import tomllib

import numpy as np
import pytest
from conftest import EMULATOR_LATENCY, EMULATOR_START_TIMEOUT

from hashi_plan import load_robot
from hashi_plan.errors import InputError
from hashi_plan.execute import XC330Emulator, build_stream
from hashi_plan.execute.dynamixel import (
    BusError,
    DynamixelOptions,
    bus_rate_limit,
    execute_stream,
)
from hashi_plan.execute.homing import HomingOptions
from hashi_plan.items import load_item
from hashi_plan.primitives.grasp.solve import plan_grasp
from hashi_plan.robot.geometry import robots_dir

# The XC330 runs up to 4 Mbps; 57 600 is too slow for 100 Hz. The emulator starts homed here,
# so that these tests are about streaming; homing has its own tests below. The latency
# allowance is the emulator's (conftest.EMULATOR_LATENCY).
FAST = DynamixelOptions(
    baud=1_000_000,
    homing=HomingOptions(method="none"),
    latency=EMULATOR_LATENCY,
    start_timeout=EMULATOR_START_TIMEOUT,
)


@pytest.fixture(scope="module")
def grape_plan(paper_robot):
    return plan_grasp(paper_robot, load_item("grape"))


@pytest.fixture(scope="module")
def stream(paper_robot, grape_plan):
    return build_stream(paper_robot, grape_plan)


@pytest.fixture
def layout(paper_robot):
    return {s.id: s.model for s in paper_robot.servos.servos}


def test_a_full_plan_runs_and_the_servos_follow(paper_robot, stream, layout):
    """On the emulator's virtual clock each sample (a SYNC WRITE and a SYNC READ) moves the
    servos on by one period of the stream, whatever the load on the host: every servo then
    reads within one sample's motion of the goal written a sample earlier, and after the
    last sample settles on the last goal."""
    period = 1.0 / stream.rate
    with XC330Emulator(layout, homed=True, clock="virtual", step=0.5 * period) as emulator:
        report = execute_stream(paper_robot, stream, emulator.port, FAST)
        emulator.tick(1.0)
        final = [emulator.servos[i].get("present_position") for i in stream.ids]
    assert report.completed and report.fault is None and report.sent == len(stream.t)
    step = np.abs(np.diff(stream.goal, axis=0)).max(axis=0)
    assert np.all(report.tracking_error <= step), (report.tracking_error, step)
    np.testing.assert_array_equal(final, stream.goal[-1])


@pytest.mark.parametrize(
    ("fault", "servo", "message"),
    [
        ("silent", 2, "no valid answer"),
        ("crc", 6, "no valid answer"),
        ("hardware", 4, "hardware error 0x20: overload"),
        ("stall", 3, "tracking error"),
    ],
)
def test_each_fault_stops_the_stream_at_its_sample(
    paper_robot, stream, layout, fault, servo, message
):
    at = 20  # during the approach, when the yaw horns move
    # Only the stall needs a tight tracking threshold (the stalled yaw horn falls ~40 ticks
    # behind over the approach); the others keep the default.
    tracking = 12 if fault == "stall" else DynamixelOptions().tracking_error
    options = dataclasses.replace(FAST, tracking_error=tracking, on_fault="release")
    period = 1.0 / stream.rate
    with XC330Emulator(layout, homed=True, clock="virtual", step=0.5 * period) as emulator:
        emulator.inject(servo, fault, after_sync_writes=at)
        report = execute_stream(paper_robot, stream, emulator.port, options)
        goals = {i: emulator.servos[i].get("goal_position") for i in stream.ids}
        torque = {i: emulator.servos[i].get("torque_enable") for i in stream.ids}
        writes = emulator.sync_writes
    assert not report.completed and message in report.fault
    assert report.fault_servo == servo and f"servo {servo}" in report.fault
    # The at-th SYNC WRITE (sample at - 1) arms the fault. On the virtual clock a servo reads a
    # sample behind its goals: the stalled horn stays at sample at - 2's goal, and the fault is
    # the first sample whose previous goal is more than the threshold from there; the others
    # fail the read-back of sample at - 1 itself.
    if fault == "stall":
        column = list(stream.ids).index(servo)
        behind = np.abs(stream.goal[:, column] - stream.goal[at - 2, column])
        expected = at + int(np.argmax(behind[at - 1 :] > tracking))
    else:
        expected = at - 1
    assert report.fault_sample == expected < len(stream.t) - 1
    # nothing after the fault was sent: the last goal is the fault sample's, and no more writes
    assert writes == report.sent == report.fault_sample + 1
    for j, servo_id in enumerate(stream.ids):
        if servo_id != servo or fault in ("hardware", "stall"):
            assert goals[servo_id] == stream.goal[report.sent - 1, j]
    assert all(torque[i] == 0 for i in stream.ids if i != servo or fault != "silent")


def test_a_lost_status_packet_is_repeated_not_a_fault(paper_robot, stream, layout):
    """A lost ping answer and a lost read-back answer mid-stream: with the default retries the
    run completes and counts them; with none, the first loss (the first packet) stops set-up.
    (The count is a lower bound: a host under load can lose a packet of its own.)"""
    at = 30
    with XC330Emulator(layout, homed=True) as emulator:
        emulator.inject(1, "lose")  # the answer to the first ping
        emulator.inject(3, "lose", after_sync_writes=at)
        report = execute_stream(paper_robot, stream, emulator.port, FAST)
        lost = {i for i, servo in emulator.servos.items() if "lose" in servo.faults}
    assert FAST.retries > 0 and not lost
    assert report.completed and report.fault is None and report.sent == len(stream.t)
    assert report.repeated >= 2
    no_retries = dataclasses.replace(FAST, retries=0)
    with (
        XC330Emulator(layout, homed=True) as emulator,
        pytest.raises(BusError, match="servo 1 does not answer a ping"),
    ):
        emulator.inject(1, "lose")
        execute_stream(paper_robot, stream, emulator.port, no_retries)


def test_bus_retries_must_be_a_whole_number(paper_robot, stream):
    for bad in (-1, 1.5, True):
        with pytest.raises(InputError, match="retries must be a whole number"):
            execute_stream(paper_robot, stream, "/dev/null", dataclasses.replace(FAST, retries=bad))


def test_bus_writes_round_trip_signed_values_and_refuse_what_does_not_fit(layout):
    """Through the real SDK: a negative 2-byte drive reads back as written (two's
    complement), and a value too wide for its address is refused before anything is sent."""
    from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

    from hashi_plan.execute.bus import Bus
    from hashi_plan.execute.protocol import ADDRESS, signed

    with XC330Emulator(layout, homed=True) as emulator:
        port = PortHandler(emulator.port)
        assert port.openPort() and port.setBaudRate(1_000_000)
        bus = Bus(port, PacketHandler(2.0), COMM_SUCCESS, retries=2)
        try:
            bus.write(1, 2, ADDRESS["goal_pwm"], -300)
            assert signed(bus.read(1, 2, ADDRESS["goal_pwm"]), 16) == -300
            assert emulator.servos[1].get("goal_pwm") == -300
            sent = emulator.packets
            with pytest.raises(InputError, match="70000 does not fit the 2 bytes at address 100"):
                bus.write(1, 2, ADDRESS["goal_pwm"], 70_000)
            assert emulator.packets == sent
        finally:
            port.closePort()


def test_setup_checks_the_bus(paper_robot, stream, layout):
    wrong = dict(layout)
    wrong[5] = "XC330-T181"
    with (
        XC330Emulator(wrong, homed=True) as emulator,
        pytest.raises(BusError, match="servo 5 is model 1210"),
    ):
        execute_stream(paper_robot, stream, emulator.port, FAST)
    missing = {k: v for k, v in layout.items() if k != 6}
    with XC330Emulator(missing, homed=True) as emulator, pytest.raises(BusError, match="servo 6"):
        execute_stream(paper_robot, stream, emulator.port, FAST)


def test_a_stream_faster_than_the_bus_is_refused(paper_robot, stream):
    assert bus_rate_limit(57_600) < 100.0 < bus_rate_limit(1_000_000)
    with pytest.raises(InputError, match="does not fit a 57600 baud bus"):
        execute_stream(paper_robot, stream, "/dev/null", dataclasses.replace(FAST, baud=57_600))
    with pytest.raises(InputError, match="homing is required"):
        execute_stream(paper_robot, stream, "/dev/null", DynamixelOptions(baud=1_000_000))
    for wait in (0.0, -1.0, float("nan"), True, 4000.0):
        with pytest.raises(InputError, match=r"start_timeout must be in \(0, 3600\] s"):
            bad = dataclasses.replace(FAST, start_timeout=wait)
            execute_stream(paper_robot, stream, "/dev/null", bad)


@contextlib.contextmanager
def _interrupt_when(condition, timeout: float = 20.0):
    """While the block runs, interrupt this (main) thread as Ctrl-C does as soon as
    ``condition()`` holds; never after the block (a test that fails inside it must not
    interrupt the tests after it). The watcher checks and interrupts under a lock that the
    block's end takes too, so an interrupt is either sent while the block runs or not at all;
    one sent just as the block returned, and not yet delivered, is taken here."""
    done = threading.Event()
    lock = threading.Lock()
    sent = threading.Event()

    def watch():
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with lock:
                if done.is_set():
                    return
                if condition():
                    sent.set()
                    _thread.interrupt_main()
                    return
            time.sleep(0.001)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    try:
        yield
    finally:
        with lock:
            done.set()
        thread.join()
        if sent.is_set():
            # a KeyboardInterrupt the block did not take is delivered at the latest at the
            # next bytecode boundary: take it here, inside the helper
            with contextlib.suppress(KeyboardInterrupt):
                for _ in range(100):
                    time.sleep(0.0001)


@pytest.mark.parametrize("on_fault", ["hold", "release"])
def test_ctrl_c_stops_the_stream_between_samples(paper_robot, stream, layout, on_fault):
    """A real SIGINT to this (main) thread, as Ctrl-C sends, while streaming."""
    with XC330Emulator(layout, homed=True) as emulator:
        options = dataclasses.replace(FAST, on_fault=on_fault)
        with _interrupt_when(lambda: emulator.sync_writes >= 15):
            report = execute_stream(paper_robot, stream, emulator.port, options)
        emulator.drained()  # anything still in flight has arrived now
        writes = emulator.sync_writes
        goals = [emulator.servos[i].get("goal_position") for i in stream.ids]
        torque = [emulator.servos[i].get("torque_enable") for i in stream.ids]
    assert not report.completed and "interrupted" in report.fault
    assert 15 <= report.sent == writes == report.fault_sample < len(stream.t)
    np.testing.assert_array_equal(goals, stream.goal[report.sent - 1])
    assert torque == [1 if on_fault == "hold" else 0] * 6


def _mirrored_leadscrews(folder, robot, plan):
    """``robot`` with both leadscrews mirrored in ``servos.toml`` (sign +1, ticks 0..14336:
    travel toward the tips is rising ticks) and the stream of ``plan`` in its units."""
    shipped = robots_dir()
    for name in ("hashi.toml", "hashi.urdf", "hashi_as_built.urdf"):
        shutil.copy(shipped / name, folder / name)
    with open(shipped / "servos.toml", "rb") as file:
        doc = tomllib.load(file)
    lines = [f"{key} = {value!r}" for key, value in doc.items() if key != "servo"]
    for entry in doc["servo"]:
        if entry["role"] == "linear":
            entry.update(sign=1, tick_min=0, tick_max=-entry["tick_min"])
        lines += ["[[servo]]"] + [f"{k} = {json.dumps(v)}" for k, v in entry.items()]
    (folder / "servos.toml").write_text("\n".join(lines).replace("'", '"') + "\n")
    mirrored = load_robot(robot.profile, robot_dir=folder)
    sticks = tuple(
        dataclasses.replace(s, ticks=mirrored.joints_to_ticks(k, s.joints))
        for k, s in enumerate(plan.sticks)
    )
    return mirrored, build_stream(mirrored, dataclasses.replace(plan, sticks=sticks))


@pytest.mark.parametrize("linear_sign", [-1, 1])
@pytest.mark.parametrize("method", ["endstop", "current"])
def test_homing_finds_travel_zero_from_an_unhomed_start(
    paper_robot, grape_plan, layout, method, linear_sign, tmp_path
):
    """Both homing methods, on the authors' leadscrews (sign -1) and on mirrored ones (+1:
    the switch lies toward smaller raw counts, and the stop beyond it). On the virtual clock
    each transaction (a read, a write, an endstop query) moves the axes on by STEP, so where
    homing stops does not depend on the host's load."""
    robot, stream = paper_robot, build_stream(paper_robot, grape_plan)
    if linear_sign == 1:
        robot, stream = _mirrored_leadscrews(tmp_path, paper_robot, grape_plan)
        assert stream.goal[:, list(stream.ids).index(1)].max() > 0  # it does run mirrored
    step = 0.005
    with XC330Emulator(layout, linear_sign=linear_sign, clock="virtual", step=step) as emulator:
        homing = HomingOptions(method=method, endstop_port=emulator.endstop_port)
        axes = [emulator.servos[i] for i in emulator.linear]
        assert all(a.get("present_position") < 4096 and not a.switch_closed for a in axes)
        options = dataclasses.replace(FAST, homing=homing)
        report = execute_stream(robot, stream, emulator.port, options)
        offsets = {a.id: a.get("homing_offset") for a in axes}
        switches = {a.id: a.switch for a in axes}
    assert report.completed, report.fault
    assert report.homing_offsets == offsets
    # Travel 0 (tick 0) is where the emulated switch closes: by the switch, to within the
    # slow approach's motion over one poll's transactions (the endstop query, then for each
    # axis its stop and its read: 5 steps), and a tick of rounding; by the current, the stop's
    # distance rounded to a tick.
    rated = 104.0 / 60.0 * 4096.0  # the T181's no-load speed [tick/s]
    slow = rated * (homing.pwm // 8) / 885.0
    allowed = (slow * step * (1 + 2 * len(axes)) + 1.0) if method == "endstop" else 1.0
    for servo_id, offset in offsets.items():
        assert abs(offset + switches[servo_id]) <= allowed, (offset, switches[servo_id])


def test_homing_that_finds_nothing_times_out_and_stops_the_axes(paper_robot, stream, layout):
    with XC330Emulator(layout) as emulator:
        emulator.inject(4, "stall")  # stick 1's leadscrew does not move
        homing = HomingOptions(endstop_port=emulator.endstop_port, timeout=1.5)
        with pytest.raises(
            BusError, match=r"linear servo\(s\) \[4\] did not reach the endstop switch"
        ):
            execute_stream(
                paper_robot, stream, emulator.port, dataclasses.replace(FAST, homing=homing)
            )
        assert [emulator.servos[i].get("goal_pwm") for i in emulator.linear] == [0, 0]


def test_ctrl_c_while_homing_stops_the_axes(paper_robot, stream, layout):
    with XC330Emulator(layout) as emulator:
        emulator.inject(1, "stall")  # keeps homing going until the interrupt
        homing = HomingOptions(endstop_port=emulator.endstop_port)
        options = dataclasses.replace(FAST, homing=homing)
        with _interrupt_when(lambda: emulator.servos[4].get("operating_mode") == 16):
            report = execute_stream(paper_robot, stream, emulator.port, options)
        pwm = [emulator.servos[i].get("goal_pwm") for i in emulator.linear]
        writes = emulator.sync_writes
    assert report.fault == "interrupted while homing" and report.sent == writes == 0
    assert pwm == [0, 0]


def test_homing_options_name_the_valid_choices():
    with pytest.raises(InputError, match="'endstop', 'current', 'none'"):
        HomingOptions(method="switch")
    with pytest.raises(InputError, match="needs endstop_port"):
        HomingOptions()
    with pytest.raises(InputError, match=r"1\.\.885"):
        HomingOptions(method="current", pwm=1000)


def test_a_silent_endstop_controller_stops_homing(paper_robot, stream, layout):
    import os

    mute, idle = os.openpty()  # a serial line with nobody on the other end
    try:
        with XC330Emulator(layout) as emulator:
            homing = HomingOptions(endstop_port=os.ttyname(idle))
            options = dataclasses.replace(FAST, homing=homing)
            with pytest.raises(BusError, match=r"endstop controller .* answered b''"):
                execute_stream(paper_robot, stream, emulator.port, options)
            assert [emulator.servos[i].get("goal_pwm") for i in emulator.linear] == [0, 0]
    finally:
        os.close(mute)
        os.close(idle)


def test_homing_by_the_current_times_out_naming_the_axis_and_stops_them(
    paper_robot, stream, layout
):
    """A leadscrew that does not move never draws its stall current: homing by the current
    gives up at its timeout, names that axis, and leaves both axes without drive."""
    with XC330Emulator(layout) as emulator:
        emulator.inject(1, "stall")
        homing = HomingOptions(method="current", timeout=1.0)
        with pytest.raises(
            BusError, match=r"linear servo\(s\) \[1\] did not reach the mechanical stop within 1 s"
        ):
            execute_stream(
                paper_robot, stream, emulator.port, dataclasses.replace(FAST, homing=homing)
            )
        assert [emulator.servos[i].get("goal_pwm") for i in emulator.linear] == [0, 0]


def test_homing_from_an_axis_already_on_its_switch(paper_robot, stream, layout):
    """Both platforms power up with their switches closed: homing backs off and finds the
    closing again, to within the slow approach's resolution (as from below). On the virtual
    clock, as the homing test above: on the wall clock a loaded host let the slow approach
    run 18 ticks past the switch between two polls."""
    step = 0.005
    with XC330Emulator(layout, linear_start=0, clock="virtual", step=step) as emulator:
        axes = [emulator.servos[i] for i in emulator.linear]
        assert all(a.switch_closed for a in axes)
        homing = HomingOptions(endstop_port=emulator.endstop_port)
        report = execute_stream(
            paper_robot, stream, emulator.port, dataclasses.replace(FAST, homing=homing)
        )
        switches = {a.id: a.switch for a in axes}
    assert report.completed, report.fault
    # the slow approach's motion over one poll's transactions (see the test above)
    rated = 104.0 / 60.0 * 4096.0  # the T181's no-load speed [tick/s]
    allowed = rated * (homing.pwm // 8) / 885.0 * step * (1 + 2 * len(axes)) + 1.0
    for servo_id, offset in report.homing_offsets.items():
        assert abs(offset + switches[servo_id]) <= allowed


def test_a_servo_lost_while_homing_stops_homing_naming_it(paper_robot, stream, layout):
    """Stick 1's leadscrew stops answering once homing drives it (PWM mode): homing stops
    with an error naming that servo and when, and the other axis is left without drive."""
    with XC330Emulator(layout) as emulator:
        lost = emulator.servos[4]

        def lose_when_driven():
            deadline = time.monotonic() + 20.0
            while lost.get("operating_mode") != 16 and time.monotonic() < deadline:
                time.sleep(0.001)
            emulator.inject(4, "silent")

        watcher = threading.Thread(target=lose_when_driven, daemon=True)
        watcher.start()
        homing = HomingOptions(endstop_port=emulator.endstop_port)
        with pytest.raises(BusError, match=r"^servo 4: .* while homing"):
            execute_stream(
                paper_robot, stream, emulator.port, dataclasses.replace(FAST, homing=homing)
            )
        watcher.join(timeout=5.0)
        assert emulator.servos[1].get("goal_pwm") == 0


def test_a_servo_that_never_moves_is_a_fault_with_the_default_limits(paper_robot, stream, layout):
    """Stick 0's yaw horn stalled from the first sample on (it reached the start pose), every
    option at its default: the
    stream commands it 40 ticks from its start while it has not moved, and the run stops
    there naming it (the tracking error, 200 ticks, is more than the horn's whole motion)."""
    options = dataclasses.replace(FAST, on_fault="release")
    assert options.stall == 40 and options.tracking_error == 200
    period = 1.0 / stream.rate
    with XC330Emulator(layout, homed=True, clock="virtual", step=0.5 * period) as emulator:
        emulator.inject(3, "stall", after_sync_writes=1)
        report = execute_stream(paper_robot, stream, emulator.port, options)
    assert not report.completed and report.fault_servo == 3
    assert report.fault.startswith("servo 3 does not follow: commanded 40 ticks")
    yaw = list(stream.ids).index(3)
    commanded = np.abs(stream.goal[:, yaw] - stream.goal[0, yaw])
    # the fault comes the sample after the goal 40 ticks away was written
    assert report.fault_sample == int(np.argmax(commanded >= 40)) + 1
    # the others follow: stopping is the stall's doing, not theirs
    assert np.all(np.delete(report.tracking_error, yaw) <= 3)


def test_hardware_error_bits_are_named():
    """The e-Manual's own example, 0x05: input voltage and overheating; the emulator's
    overload, 0x20; an unknown bit is shown as such."""
    from hashi_plan.execute.protocol import hardware_error_names

    assert hardware_error_names(0x05) == ["input voltage out of its range", "overheating"]
    assert hardware_error_names(0x20) == ["overload (a persistent load beyond its maximum output)"]
    assert hardware_error_names(0x42)[-1] == "unknown bits 0x42"
    assert hardware_error_names(0) == []


def test_a_servo_that_stalls_midway_is_a_fault(paper_robot, stream, layout):
    """Stick 1's leadscrew follows for 40 samples (10 ticks), then stops: with the check at
    20 ticks it is seen following once (20 ticks commanded, 10 moved: a quarter and more),
    and 20 ticks of command later, not having moved, it stops the run, named."""
    options = dataclasses.replace(FAST, on_fault="release", stall=20)
    period = 1.0 / stream.rate
    linear = list(stream.ids).index(4)
    travel = np.abs(stream.goal[:, linear] - stream.goal[0, linear])
    assert travel[40] >= 10 and travel.max() >= 40 + 10  # it moves before and after
    with XC330Emulator(layout, homed=True, clock="virtual", step=0.5 * period) as emulator:
        emulator.inject(4, "stall", after_sync_writes=40)
        report = execute_stream(paper_robot, stream, emulator.port, options)
    assert not report.completed and report.fault_servo == 4
    assert "servo 4 does not follow: commanded 20 ticks" in report.fault
    # the fault comes the sample after the goal 40 ticks from the start was written
    assert report.fault_sample == int(np.argmax(travel >= 40)) + 1
