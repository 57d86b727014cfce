"""The XC330 emulator, driven by the real dynamixel_sdk over a pseudo-terminal."""

from __future__ import annotations

import time

import pytest
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

from hashi_plan.execute.emulator import XC330Emulator
from hashi_plan.execute.protocol import crc16, packet, stuff, unstuff

LAYOUT = {1: "XC330-T181", 2: "XC330-T288", 3: "XC330-T288"}


def test_packet_matches_the_e_manual_example():
    """Protocol 2.0 e-Manual: Read ID 1, address 132, 4 bytes is FF FF FD 00 01 07 00 02 84 00
    04 00 1D 15 (CRC 0x151D)."""
    expected = bytes.fromhex("FFFFFD0001070002840004001D15")
    assert packet(1, 0x02, bytes([0x84, 0x00, 0x04, 0x00])) == expected
    assert crc16(expected[:-2]) == 0x151D


def test_byte_stuffing_round_trips():
    data = bytes([0x03, 0xFF, 0xFF, 0xFD, 0x01, 0xFF, 0xFF, 0xFD])
    stuffed = stuff(data)
    assert stuffed == bytes([0x03, 0xFF, 0xFF, 0xFD, 0xFD, 0x01, 0xFF, 0xFF, 0xFD, 0xFD])
    assert unstuff(stuffed) == data


@pytest.fixture
def bus():
    with XC330Emulator(LAYOUT) as emulator:
        port = PortHandler(emulator.port)
        assert port.openPort() and port.setBaudRate(57600)
        yield emulator, port, PacketHandler(2.0)
        port.closePort()


def _wait_for(condition, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return False


def _must(call, *args) -> tuple:
    """``call(*args)``, an SDK transaction that must succeed, repeated (a read or a write of a
    value changes nothing the second time) while its status packet is lost, as the emulator's
    thread can miss the SDK's packet timeout on a loaded machine; the SDK's last answer."""
    for _ in range(5):
        answer = call(*args)
        if answer[-2] == COMM_SUCCESS:  # reads answer (value, result, error)
            break
    return answer


def _position(sdk, port, servo: int) -> int:
    """The servo's present position, a read that must succeed (a failed read's value is 0,
    not a position)."""
    value, result, _ = _must(sdk.read4ByteTxRx, port, servo, 132)
    if result != COMM_SUCCESS:
        raise AssertionError(f"servo {servo}: its present position could not be read 5 times")
    return value


def test_ping_read_write_and_motion(bus):
    _, port, sdk = bus
    for servo_id, model in LAYOUT.items():
        number, result, error = sdk.ping(port, servo_id)
        assert result == COMM_SUCCESS and error == 0
        assert number == {"XC330-T181": 1210, "XC330-T288": 1220}[model]
    assert sdk.ping(port, 9)[1] != COMM_SUCCESS  # nobody at ID 9
    assert _must(sdk.write1ByteTxRx, port, 2, 11, 3) == (COMM_SUCCESS, 0)  # position mode
    assert _must(sdk.write1ByteTxRx, port, 2, 64, 1) == (COMM_SUCCESS, 0)  # torque on
    assert _must(sdk.write1ByteTxRx, port, 2, 11, 4)[1] != 0  # EEPROM is locked with torque on
    assert _must(sdk.write4ByteTxRx, port, 2, 112, 10) == (COMM_SUCCESS, 0)  # 2.29 rev/min
    assert _must(sdk.write4ByteTxRx, port, 2, 116, 2148) == (COMM_SUCCESS, 0)
    # 2.29 rev/min is 156 ticks/s: the 100 ticks take 0.64 s, so the horn is on its way
    time.sleep(0.05)
    midway, result, _ = _must(sdk.read4ByteTxRx, port, 2, 132)
    assert result == COMM_SUCCESS and 2048 < midway < 2148
    assert _wait_for(lambda: _must(sdk.read4ByteTxRx, port, 2, 132)[0] == 2148)
    assert _must(sdk.write4ByteTxRx, port, 2, 132, 0)[1] != 0  # present position is read-only


def test_sync_write_and_sync_read(bus):
    _, port, sdk = bus
    for servo_id in (2, 3):
        _must(sdk.write1ByteTxRx, port, servo_id, 64, 1)
    writer = GroupSyncWrite(port, sdk, 116, 4)
    for servo_id, goal in ((2, 2000), (3, 2100)):
        assert writer.addParam(servo_id, list(goal.to_bytes(4, "little")))
    assert writer.txPacket() == COMM_SUCCESS
    assert _wait_for(lambda: _must(sdk.read4ByteTxRx, port, 3, 132)[0] == 2100)
    reader = GroupSyncRead(port, sdk, 132, 4)
    for servo_id in (2, 3):
        reader.addParam(servo_id)
    assert reader.txRxPacket() == COMM_SUCCESS
    assert [reader.getData(i, 132, 4) for i in (2, 3)] == [2000, 2100]


def test_injected_faults_reach_the_sdk(bus):
    emulator, port, sdk = bus
    emulator.inject(1, "hardware")
    _, result, error = _must(sdk.read1ByteTxRx, port, 1, 70)
    assert result == COMM_SUCCESS and error & 0x80  # alert bit in the status packet
    assert _must(sdk.read1ByteTxRx, port, 1, 70)[0] != 0  # hardware error status set
    emulator.inject(3, "crc")
    assert sdk.read4ByteTxRx(port, 3, 132)[1] != COMM_SUCCESS
    emulator.inject(2, "silent")
    assert sdk.read4ByteTxRx(port, 2, 132)[1] != COMM_SUCCESS
    emulator.inject(1, "stall")
    start = _position(sdk, port, 1)
    _must(sdk.write1ByteTxRx, port, 1, 64, 1)
    _must(sdk.write4ByteTxRx, port, 1, 116, start + 500)
    time.sleep(0.1)
    assert _position(sdk, port, 1) == start  # stalled: no motion
    with pytest.raises(ValueError, match="valid"):
        emulator.inject(1, "smoke")


def test_pwm_drive_reaches_the_endstop_switch_then_the_stop(bus):
    """A leadscrew axis in PWM mode runs to its switch, which the endstop controller reports
    over its own serial line, then to the mechanical stop, where it draws the stall current."""
    import serial

    emulator, port, sdk = bus
    switch = serial.Serial(emulator.endstop_port, 115200, timeout=1.0)

    def closed() -> bool:
        switch.write(b"?\n")
        return switch.readline() == b"1\n"  # one leadscrew on this bus

    assert not closed()
    start = _position(sdk, port, 1)
    assert _must(sdk.write1ByteTxRx, port, 1, 11, 16) == (COMM_SUCCESS, 0)  # PWM mode
    assert _must(sdk.write1ByteTxRx, port, 1, 64, 1) == (COMM_SUCCESS, 0)
    assert _must(sdk.write2ByteTxRx, port, 1, 100, 885) == (COMM_SUCCESS, 0)  # full drive
    assert _wait_for(closed)
    # rated 104 rev/min is 7100 ticks/s: the 1638 + 205 ticks to the stop take 0.26 s
    assert _wait_for(lambda: _must(sdk.read2ByteTxRx, port, 1, 126)[0] >= 790)  # 0.80 A, in mA
    stop = _position(sdk, port, 1)
    assert stop - start == 1638 + 205
    time.sleep(0.05)
    assert _position(sdk, port, 1) == stop  # it goes no further
    _must(sdk.write2ByteTxRx, port, 1, 100, (-885) & 0xFFFF)  # and back, off the switch
    assert _wait_for(lambda: not closed())
    switch.close()


def test_a_late_answer_is_never_taken_for_the_next_ones():
    """The race of a late status packet, made deterministic: the emulator is held while a
    read of the model number (2 bytes) times out, every retry with it, and while a read of
    ``torque_enable`` (1 byte) is sent; then it answers all of them, in order, the late ones
    first. The SDK's own ``readRx`` took the first answer of the servo's ID: 196, the model
    number's low byte (1220 = 0x04C4). The bus takes only an answer of its read's length."""
    import re
    import threading

    from dynamixel_sdk import COMM_RX_TIMEOUT

    from hashi_plan.errors import BusError
    from hashi_plan.execute.bus import Bus
    from hashi_plan.execute.protocol import ADDRESS

    with XC330Emulator(LAYOUT) as emulator:
        port = PortHandler(emulator.port)
        assert port.openPort() and port.setBaudRate(1_000_000)
        bus = Bus(port, PacketHandler(2.0), COMM_SUCCESS, retries=1)
        read = {}
        try:
            with emulator.held():
                with pytest.raises(BusError, match=re.escape(bus.describe(COMM_RX_TIMEOUT))):
                    bus.read(2, 2, ADDRESS["model_number"])
                sent = emulator.unread()
                reader = threading.Thread(
                    target=lambda: read.update(value=bus.read(2, 1, ADDRESS["torque_enable"]))
                )
                reader.start()
                # the READ packet (14 bytes) is on the line before the emulator answers
                assert _wait_for(lambda: emulator.unread() >= sent + 14)
            reader.join(timeout=5.0)
            assert not reader.is_alive()
            assert read["value"] == emulator.servos[2].get("torque_enable") == 0
            # and the late answers are gone: the next read is the servo's own
            assert bus.read(2, 2, ADDRESS["model_number"]) == 1220
        finally:
            port.closePort()
