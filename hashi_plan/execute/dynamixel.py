"""Execute a servo stream on Dynamixel XC330 servos through ``dynamixel_sdk`` (Protocol 2.0).

:func:`execute_stream` opens the port (a U2D2, or :class:`~hashi_plan.execute.emulator.
XC330Emulator`'s pseudo-terminal), pings the six IDs and checks their model numbers, sets the
operating modes (position for pitch and yaw) with torque off, turns torque on, homes the
linear axes (:mod:`hashi_plan.execute.homing`: by the endstop switches, by the motor current at
the mechanical stop, or not at all), drives every servo to the stream's first goal and waits
for it, and streams: each sample is one group sync write of profile
acceleration, profile velocity and goal position (addresses 108, 112 and 116 are contiguous),
followed by a group sync read of hardware error status and present position.

It stops at the first fault: no answer, a corrupt status packet, an error bit, a hardware error,
tracking error above the threshold, or an interrupt (Ctrl-C). Nothing after the fault is sent;
torque is then held or released as configured, and the report says what happened and at which
sample. Ctrl-C is taken between bus transactions, never inside one, so no packet is cut short.
"""

from __future__ import annotations

import dataclasses
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hashi_plan.errors import BusError, InputError, LimitError, SensorError
from hashi_plan.execute.bus import Bus, latency_port
from hashi_plan.execute.homing import HomingInterrupted, HomingOptions, home_linear_axes
from hashi_plan.execute.protocol import (
    ADDRESS,
    MODELS,
    OPERATING_MODES,
    hardware_error_names,
    signed,
)
from hashi_plan.execute.report import ExecutionReport
from hashi_plan.execute.stream import VELOCITY_UNIT, ServoStream
from hashi_plan.robot.model import Robot
from hashi_plan.robot.servos import ROLES

if TYPE_CHECKING:
    from hashi_plan.control.loop import SqueezeLoop

#: Bytes of one cycle on the wire: sync write of 12 bytes x 6 servos, sync read request, and
#: six status packets of (error + 66 bytes from address 70 to 135) + framing.
_WRITE_BYTES = 14 + 6 * 13
_READ_BYTES = 14 + 6 + 6 * (11 + 66)

#: Polls in a row without a tick's change after which a servo short of the start pose is
#: stalled (:func:`_move_to_start`): 0.3 s or more at its 10 ms pause between polls.
STUCK_POLLS = 25


@dataclass(frozen=True)
class DynamixelOptions:
    """Bus and fault settings.

    Attributes:
        baud: bus rate [bit/s] (the authors' script: 57 600).
        tracking_error: largest allowed |goal - present| [tick] before it counts as a fault.
        stall: a servo counts as not following (a fault) once the stream has commanded it
            this many ticks on from where it was last seen following while it moved less
            than a quarter of that [tick] (0: not checked; :class:`_StallWatch`). The
            tracking error alone lets a stalled horn through: the whole approach moves a yaw
            horn 52-64 ticks, a quarter of the default ``tracking_error``; a servo that
            lags, as one on a loaded bus does, still moves.
        on_fault: ``"hold"`` keeps torque on at the last goal, ``"release"`` turns it off.
        real_time: pace the samples at the stream's rate (off only for tests on an emulator).
        check_bandwidth: refuse a stream whose cycle does not fit the bus at ``baud``.
        start_tolerance: how close every servo must be to the stream's first goal before
            streaming starts [tick].
        start_timeout: how long the servos may take to get there [s] (wall clock: an
            emulator on a virtual clock moves them per transaction, which a loaded host runs
            slowly, so its tests allow more).
        retries: repetitions of a transaction whose status packet was lost before it counts
            as a fault (:mod:`hashi_plan.execute.bus`; 0: the first loss stops the run).
        latency: the adapter's USB latency allowance [s]: a status packet is waited for its
            bytes' time, twice this and 2 ms (:func:`~hashi_plan.execute.bus.latency_port`;
            the SDK's 16 ms is the U2D2's default latency timer).
        homing: how the linear axes are homed; required (there is no safe default: the
            endstop controller's port, the mechanical stop, or trusting the servos).
    """

    homing: HomingOptions | None = None
    baud: int = 57600
    tracking_error: int = 200
    stall: int = 40
    on_fault: str = "hold"
    real_time: bool = True
    check_bandwidth: bool = True
    start_tolerance: int = 4
    start_timeout: float = 5.0
    retries: int = 2
    latency: float = 0.016


def bus_rate_limit(baud: int) -> float:
    """Highest sample rate [Hz] whose write and read-back fit the bus at ``baud`` (10 bits a
    byte: start, 8 data, stop)."""
    return baud / (10.0 * (_WRITE_BYTES + _READ_BYTES))


def execute_stream(
    robot: Robot,
    stream: ServoStream,
    port_name: str,
    options: DynamixelOptions,
    progress: Callable[[int, int], None] | None = None,
    loop: SqueezeLoop | None = None,
) -> ExecutionReport:
    """Run ``stream`` on the servos at ``port_name``.

    Args:
        robot: the robot (its servo layout).
        stream: the command stream, checked against the limits when it was built.
        port_name: serial device of the bus (a U2D2, or the emulator's pseudo-terminal).
        options: bus, homing and fault settings.
        progress: called as ``progress(done, total)`` after each streamed sample.
        loop: the closed loop (:class:`~hashi_plan.control.loop.SqueezeLoop`), or ``None``
            (open loop: the stream's goals as they are). Each sample's goal is then the
            loop's, from the positions read back at the last sample; a source that falls
            silent stops the run as a servo fault does (``options.on_fault``).

    Raises:
        InputError: invalid options, or a stream faster than the bus allows.
        BusError: set-up failed (a servo missing or of the wrong model, a refused write).
    """
    from dynamixel_sdk import (
        COMM_SUCCESS,
        GroupSyncRead,
        GroupSyncWrite,
        PacketHandler,
    )

    _check_options(stream, options)
    port, sdk = latency_port(port_name, options.latency), PacketHandler(2.0)
    bus = Bus(port, sdk, COMM_SUCCESS, options.retries)
    if not port.openPort() or not port.setBaudRate(options.baud):
        raise BusError(f"cannot open {port_name} at {options.baud} baud")
    interrupt = _InterruptFlag()
    phase = "set-up"
    try:
        with interrupt:
            _setup(robot, bus, options.homing.method)
            offsets = {}
            if options.homing.method != "none":
                phase = "homing"
                axes = [robot.servos.servo(stick, "linear") for stick in (0, 1)]
                try:
                    offsets = home_linear_axes(bus, axes, options.homing, interrupt.is_set)
                except HomingInterrupted:
                    return _stopped(stream, bus, options, "interrupted while homing", phase)
            phase = "moving to the start"
            writer = GroupSyncWrite(port, sdk, ADDRESS["profile_acceleration"], 12)
            reader = GroupSyncRead(
                port,
                sdk,
                ADDRESS["hardware_error_status"],
                ADDRESS["present_position"] + 4 - ADDRESS["hardware_error_status"],
            )
            for servo_id in stream.ids:
                reader.addParam(servo_id)
            if not _move_to_start(stream, bus, options, interrupt.is_set):
                return _stopped(stream, bus, options, "interrupted moving to the start", phase)
            phase = "streaming"
            commands = _Commands(robot, stream, loop)
            report = _stream(commands, bus, writer, reader, options, interrupt.is_set, progress)
            return dataclasses.replace(
                report, homing_offsets=offsets, fault_phase=None if report.completed else phase
            )
    except BusError as err:
        # a fault before the stream: the servos are left as on_fault says, and the error
        # says when and which servo
        release = options.on_fault == "release"
        if release:
            for servo_id in stream.ids:
                bus.try_write(servo_id, 1, ADDRESS["torque_enable"], 0)
        left = "torque released" if release else "torque held"
        raise BusError(f"{err} [{phase}; {left}]", servo=err.servo, phase=phase) from err
    finally:
        port.closePort()


def _check_options(stream: ServoStream, options: DynamixelOptions) -> None:
    """Refuse options a run cannot use, before the bus is opened.

    Raises:
        InputError: no homing method, a stall or latency out of range, an unknown on_fault,
            or a stream faster than the bus at ``baud`` carries.
    """
    if options.homing is None:
        raise InputError(
            "DynamixelOptions.homing is required: HomingOptions(method='endstop', "
            "endstop_port=...), method='current', or method='none' (already homed)"
        )
    if isinstance(options.stall, bool) or not (
        isinstance(options.stall, int) and options.stall >= 0
    ):
        raise InputError(f"stall must be a whole number of ticks >= 0, got {options.stall!r}")
    wait = options.start_timeout
    if isinstance(wait, bool) or not (isinstance(wait, int | float) and 0 < wait <= 3600):
        raise InputError(f"start_timeout must be in (0, 3600] s, got {wait!r}")
    latency = options.latency
    if isinstance(latency, bool) or not (isinstance(latency, int | float) and 0 < latency <= 1):
        raise InputError(f"latency must be in (0, 1] s, got {options.latency!r}")
    if options.on_fault not in ("hold", "release"):
        raise InputError(f"on_fault must be 'hold' or 'release', got {options.on_fault!r}")
    if options.check_bandwidth and stream.rate > bus_rate_limit(options.baud):
        raise InputError(
            f"a {stream.rate:g} Hz stream does not fit a {options.baud} baud bus: one cycle "
            f"needs {_WRITE_BYTES + _READ_BYTES} bytes, so at most "
            f"{bus_rate_limit(options.baud):.1f} Hz; raise the baud rate or lower the rate"
        )


class _InterruptFlag:
    """While active (main thread only), SIGINT sets a flag instead of raising, so the loops
    stop between bus transactions."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self._previous = None

    def is_set(self) -> bool:
        return self._event.is_set()

    def __enter__(self) -> _InterruptFlag:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, lambda *_: self._event.set())
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def _stopped(stream, bus: Bus, options, fault: str, phase: str) -> ExecutionReport:
    if options.on_fault == "release":
        for servo_id in stream.ids:
            bus.try_write(servo_id, 1, ADDRESS["torque_enable"], 0)
    report = ExecutionReport.stopped_before_stream(stream.ids, fault, phase)
    return dataclasses.replace(report, repeated=bus.repeated, interrupted=True)


def _setup(robot: Robot, bus: Bus, homing: str) -> None:
    for stick in (0, 1):
        for role in ROLES:
            servo = robot.servos.servo(stick, role)
            number = bus.ping(servo.id)
            expected = MODELS.get(servo.model, (None,))[0]
            if number != expected:
                raise BusError(
                    f"servo {servo.id} is model {number}, expected {servo.model} ({expected})",
                    servo=servo.id,
                )
            if role == "linear" and homing != "none":
                continue  # homing sets its modes and offset
            bus.write(servo.id, 1, ADDRESS["torque_enable"], 0)
            bus.write(servo.id, 1, ADDRESS["operating_mode"], OPERATING_MODES[servo.mode])
            bus.write(servo.id, 1, ADDRESS["torque_enable"], 1)


def _move_to_start(stream, bus: Bus, options, interrupted) -> bool:
    """Drive every servo to the stream's first goal at its rated speed and wait for it;
    ``False`` if interrupted (the servos then hold where they are).

    A servo short of its goal whose position has not changed over :data:`STUCK_POLLS` polls
    in a row is stalled: at its rated speed it moves ticks between two polls. That is counted
    in polls, not seconds, so that an emulator on a virtual clock finds it the same way under
    any load; ``options.start_timeout`` is the wall clock's backstop.

    Raises:
        BusError: a servo stalled (naming it), or the start pose not reached in time.
    """
    doing = "commanding the start pose"
    for j, servo_id in enumerate(stream.ids):
        bus.write(servo_id, 4, ADDRESS["profile_velocity"], 0, doing)  # 0: no speed profile
        bus.write(servo_id, 4, ADDRESS["goal_position"], int(stream.goal[0, j]), doing)
    deadline = time.monotonic() + options.start_timeout
    ids, goal = np.asarray(stream.ids), stream.goal[0]
    last, still = None, np.zeros(len(ids), dtype=int)
    while True:
        present = np.array(
            [
                signed(bus.read(i, 4, ADDRESS["present_position"], "moving to the start"))
                for i in ids
            ]
        )
        away = np.abs(present - goal) > options.start_tolerance
        if not np.any(away):
            return True
        if interrupted():
            for servo_id, now in zip(ids, present, strict=True):
                bus.try_write(int(servo_id), 4, ADDRESS["goal_position"], int(now))
            return False
        if last is not None:
            still = np.where(away & (present == last), still + 1, 0)
        last = present
        stuck = np.flatnonzero(still >= STUCK_POLLS)
        if stuck.size:
            j = int(stuck[0])
            raise BusError(
                f"servo {ids[j]} stalled {abs(int(present[j] - goal[j]))} ticks short of the "
                f"start pose: it did not move over {STUCK_POLLS} polls",
                servo=int(ids[j]),
            )
        if time.monotonic() > deadline:
            late = [int(i) for i in ids[away]]
            raise BusError(
                f"servo(s) {late} did not reach the start pose within "
                f"{options.start_timeout:g} s: present {present.tolist()}, goal {goal.tolist()}",
                servo=late[0] if len(late) == 1 else None,
            )
        time.sleep(0.01)


class _StallWatch:
    """A servo that does not follow: each time the stream has commanded it ``stall`` ticks
    from where it was last seen following, it must have moved at least a quarter of that;
    then that is where it was last seen following (a servo that lags, as on a loaded bus,
    still moves; one that is stalled, from the start or midway, does not)."""

    def __init__(self, stall: int) -> None:
        self.stall = stall
        self.goal: np.ndarray | None = None
        self.present: np.ndarray | None = None

    def check(self, goal: np.ndarray, present: np.ndarray):
        """``(column, commanded, moved)`` of the first servo that does not follow, or
        ``None``; ``goal`` what the servos can have reached by now, ``present`` where they
        are."""
        if self.stall <= 0:
            return None
        if self.goal is None:
            self.goal, self.present = goal.copy(), present.copy()
        commanded = np.abs(goal - self.goal)
        moved = np.abs(present - self.present)
        due = commanded >= self.stall
        late = np.flatnonzero(due & (4 * moved < commanded))
        if late.size:
            j = int(late[0])
            return j, int(commanded[j]), int(moved[j])
        self.goal[due], self.present[due] = goal[due], present[due]
        return None


class _Commands:
    """Each sample's goals and profiles: the stream's, or the closed loop's goals with the
    profile velocity raised where a pressed goal needs more to be reached in the period."""

    def __init__(self, robot: Robot, stream: ServoStream, loop: SqueezeLoop | None) -> None:
        self.robot, self.stream, self.loop = robot, stream, loop
        #: [tick per period] -> [0.229 rev/min]
        self.per_tick = stream.rate * 60.0 / robot.servos.ticks_per_revolution / VELOCITY_UNIT
        self.sent = np.array(stream.goal[0], dtype=np.int64)  # the last goals written
        self.written: list[np.ndarray] = []  # every sample's

    def row(self, k: int, present: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """Sample ``k``'s profile acceleration, profile velocity and goal per servo, from the
        positions read back at the last sample (``None`` before the first).

        Raises:
            SensorError: the loop's F/T source fell silent.
            LimitError: the read-back joints are beyond a limit the loop's estimate needs.
        """
        stream = self.stream
        acceleration, velocity = stream.profile_acceleration[k], stream.profile_velocity[k]
        goal = stream.goal[k]
        if self.loop is not None and present is not None:
            robot = self.robot
            joints = [robot.ticks_to_joints(s, goal[3 * s : 3 * s + 3]) for s in (0, 1)]
            measured = [robot.ticks_to_joints(s, present[3 * s : 3 * s + 3]) for s in (0, 1)]
            looped = self.loop.command(float(stream.t[k]), np.array(joints), np.array(measured))
            goal = np.concatenate([robot.joints_to_ticks(s, looped[s]) for s in (0, 1)])
            needed = np.ceil(np.abs(goal - self.sent) * self.per_tick).astype(np.int64)
            velocity = np.maximum(velocity, needed)
        self.sent = np.asarray(goal, dtype=np.int64)
        return acceleration, velocity, self.sent

    def confirm(self) -> None:
        """The last row was written."""
        self.written.append(self.sent)


def _stream(
    commands: _Commands, bus: Bus, writer, reader, options, interrupted, progress
) -> ExecutionReport:
    stream = commands.stream
    ids = stream.ids
    present_log, worst = [], np.zeros(len(ids), dtype=np.int64)
    fault, fault_sample, fault_servo, sent = None, None, None, 0
    watch = _StallWatch(options.stall)
    start = time.monotonic()
    reference = stream.goal[0]  # the goal written a sample earlier: where the servos can be
    for k in range(len(stream.t)):
        if interrupted():
            fault, fault_sample = "interrupted (Ctrl-C)", k
            break
        if options.real_time:
            delay = start + k / stream.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        try:
            rows = commands.row(k, present_log[-1] if present_log else None)
        except SensorError as err:  # stop as for a servo fault: nothing more is written
            fault, fault_sample = f"F/T sensors: {err}", k
            break
        except LimitError as err:  # read-back joints the loop cannot estimate from
            fault, fault_sample = f"closed loop: {err}", k
            break
        writer.clearParam()
        for j, servo_id in enumerate(ids):
            data = b"".join(int(row[j]).to_bytes(4, "little", signed=True) for row in rows)
            writer.addParam(servo_id, list(data))
        result = writer.txPacket()  # no status packet to lose: not repeated
        if result != bus.ok:
            fault, fault_sample = f"sync write failed: {bus.describe(result)}", k
            break
        sent += 1
        commands.confirm()
        result = bus.sync_read(reader)
        if result != bus.ok:
            # the SDK's group read stops at the first servo without a valid answer, and
            # leaves that servo's data empty
            fault_servo = next((i for i in ids if not reader.data_dict.get(i)), None)
            who = "" if fault_servo is None else f"servo {fault_servo}: "
            fault, fault_sample = (
                f"{who}no valid answer to the read-back after {bus.retries + 1} tries: "
                f"{bus.describe(result)}",
                k,
            )
            break
        row = []
        for servo_id in ids:
            hardware = reader.getData(servo_id, ADDRESS["hardware_error_status"], 1)
            status_error = reader.getError(servo_id)[1] if hasattr(reader, "getError") else 0
            if hardware or status_error:
                what = ", ".join(hardware_error_names(hardware)) or "its alert bit"
                fault = f"servo {servo_id} reports hardware error 0x{hardware:02x}: {what}"
                fault_servo = servo_id
                break
            row.append(signed(reader.getData(servo_id, ADDRESS["present_position"], 4)))
        if fault:
            fault_sample = k
            break
        present = np.array(row, dtype=np.int64)
        present_log.append(present)
        error = np.abs(reference - present)
        worst = np.maximum(worst, error)
        stalled = watch.check(reference, present)
        if stalled is not None:
            j, commanded, moved = stalled
            fault_servo, fault_sample = int(ids[j]), k
            fault = (
                f"servo {ids[j]} does not follow: commanded {commanded} ticks on from where "
                f"it last followed, it moved {moved}"
            )
            break
        if np.any(error > options.tracking_error):
            j = int(np.argmax(error))
            fault_servo = int(ids[j])
            fault = (
                f"servo {ids[j]} tracking error {int(error[j])} ticks exceeds "
                f"{options.tracking_error}"
            )
            fault_sample = k
            break
        reference = rows[2]
        if progress is not None:
            progress(k + 1, len(stream.t))
    if fault and options.on_fault == "release":
        for servo_id in ids:
            bus.try_write(servo_id, 1, ADDRESS["torque_enable"], 0)
    return ExecutionReport(
        completed=fault is None,
        fault=fault,
        fault_sample=fault_sample,
        sent=sent,
        present=np.array(present_log, dtype=np.int64).reshape(-1, len(ids)),
        tracking_error=worst,
        ids=ids,
        repeated=bus.repeated,
        fault_servo=fault_servo,
        interrupted=interrupted(),
        control=None if commands.loop is None else commands.loop.trace(),
        commanded=None
        if commands.loop is None
        else np.array(commands.written, dtype=np.int64).reshape(-1, len(ids)),
    )
