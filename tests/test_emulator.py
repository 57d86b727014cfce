"""The XC330 emulator, driven by the real dynamixel_sdk over a pseudo-terminal."""

from __future__ import annotations

import time

import pytest
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from hashi_plan.execute.emulator import XC330Emulator
from hashi_plan.execute.protocol import ERR_ACCESS, crc16, packet, stuff, unstuff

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


class PatientPort(PortHandler):
    """The SDK's port, waiting up to a second for each status packet instead of its 34 ms:
    the emulator answers from a thread, which a loaded host may schedule late, and these
    tests are about what it answers, not how soon (the bus's timing has its own tests)."""

    def setPacketTimeout(self, packet_length):
        self.setPacketTimeoutMillis(1000.0)


@pytest.fixture
def bus():
    with XC330Emulator(LAYOUT, clock="virtual") as emulator:
        port = PatientPort(emulator.port)
        assert port.openPort() and port.setBaudRate(57600)
        yield emulator, port, PacketHandler(2.0)
        port.closePort()


def _position(sdk, port, servo: int) -> int:
    """The servo's present position (a read that must succeed; its error byte may carry the
    alert bit of a hardware error)."""
    value, result, _ = sdk.read4ByteTxRx(port, servo, 132)
    assert result == COMM_SUCCESS
    return value


def test_ping_read_write_and_motion(bus):
    emulator, port, sdk = bus
    for servo_id, model in LAYOUT.items():
        number, result, error = sdk.ping(port, servo_id)
        assert result == COMM_SUCCESS and error == 0
        assert number == {"XC330-T181": 1210, "XC330-T288": 1220}[model]
    assert sdk.ping(port, 9)[1] == COMM_RX_TIMEOUT  # nobody at ID 9
    assert sdk.write1ByteTxRx(port, 2, 11, 3) == (COMM_SUCCESS, 0)  # position mode
    assert sdk.write1ByteTxRx(port, 2, 64, 1) == (COMM_SUCCESS, 0)  # torque on
    assert sdk.write1ByteTxRx(port, 2, 11, 4) == (COMM_SUCCESS, ERR_ACCESS)  # EEPROM locked
    assert sdk.write4ByteTxRx(port, 2, 112, 10) == (COMM_SUCCESS, 0)  # 2.29 rev/min
    assert sdk.write4ByteTxRx(port, 2, 116, 2148) == (COMM_SUCCESS, 0)
    # 10 units of 0.229 rev/min are 156.3 ticks/s: 0.32 s takes the horn 50 ticks of 100
    speed = 10 * 0.229 / 60.0 * 4096.0
    emulator.tick(0.32)
    assert _position(sdk, port, 2) == 2048 + round(speed * 0.32)
    emulator.tick(1.0)
    assert _position(sdk, port, 2) == 2148  # there, and no further
    assert sdk.write4ByteTxRx(port, 2, 132, 0) == (COMM_SUCCESS, ERR_ACCESS)  # read-only


def test_sync_write_and_sync_read(bus):
    emulator, port, sdk = bus
    for servo_id in (2, 3):
        assert sdk.write1ByteTxRx(port, servo_id, 64, 1) == (COMM_SUCCESS, 0)
    writer = GroupSyncWrite(port, sdk, 116, 4)
    for servo_id, goal in ((2, 2000), (3, 2100)):
        assert writer.addParam(servo_id, list(goal.to_bytes(4, "little")))
    assert writer.txPacket() == COMM_SUCCESS
    while emulator.sync_writes < 1:  # a SYNC WRITE has no answer to wait for: its arrival
        time.sleep(0.001)
    emulator.tick(1.0)  # at the rated 65 rev/min, 52 ticks take 12 ms
    reader = GroupSyncRead(port, sdk, 132, 4)
    for servo_id in (2, 3):
        reader.addParam(servo_id)
    assert reader.txRxPacket() == COMM_SUCCESS
    assert [reader.getData(i, 132, 4) for i in (2, 3)] == [2000, 2100]


def test_injected_faults_reach_the_sdk(bus):
    emulator, port, sdk = bus
    emulator.inject(1, "hardware")
    _, result, error = sdk.read1ByteTxRx(port, 1, 70)
    assert result == COMM_SUCCESS and error & 0x80  # alert bit in the status packet
    assert sdk.read1ByteTxRx(port, 1, 70)[0] == 0x20  # hardware error status: overload
    emulator.inject(3, "crc")
    assert sdk.read4ByteTxRx(port, 3, 132)[1] == COMM_RX_CORRUPT
    emulator.inject(2, "silent")
    assert sdk.read4ByteTxRx(port, 2, 132)[1] == COMM_RX_TIMEOUT
    emulator.inject(1, "stall")
    start = _position(sdk, port, 1)
    assert sdk.write1ByteTxRx(port, 1, 64, 1)[0] == COMM_SUCCESS
    assert sdk.write4ByteTxRx(port, 1, 116, start + 500)[0] == COMM_SUCCESS
    emulator.tick(0.1)
    assert _position(sdk, port, 1) == start  # stalled: no motion
    with pytest.raises(ValueError, match="valid"):
        emulator.inject(1, "smoke")
    with pytest.raises(ValueError, match="valid"):
        XC330Emulator(LAYOUT, clock="sundial")


def test_pwm_drive_reaches_the_endstop_switch_then_the_stop(bus):
    """A leadscrew axis in PWM mode runs to its switch, which the endstop controller reports
    over its own serial line, then to the mechanical stop, where it draws the stall current;
    its rated 104 rev/min is 7100 ticks/s, so the 1638 ticks to the switch take 0.23 s and the
    205 more to the stop 0.03 s."""
    import serial

    from hashi_plan.execute.protocol import STALL_CURRENT

    emulator, port, sdk = bus
    switch = serial.Serial(emulator.endstop_port, 115200, timeout=1.0)

    def closed() -> bool:
        switch.write(b"?\n")
        return switch.readline() == b"1\n"  # one leadscrew on this bus

    assert not closed()
    start = _position(sdk, port, 1)
    assert sdk.write1ByteTxRx(port, 1, 11, 16) == (COMM_SUCCESS, 0)  # PWM mode
    assert sdk.write1ByteTxRx(port, 1, 64, 1) == (COMM_SUCCESS, 0)
    assert sdk.write2ByteTxRx(port, 1, 100, 885) == (COMM_SUCCESS, 0)  # full drive
    emulator.tick(0.22)
    assert not closed()
    emulator.tick(0.02)
    assert closed()
    emulator.tick(0.1)
    assert sdk.read2ByteTxRx(port, 1, 126)[0] == round(1000 * STALL_CURRENT)  # [mA]
    stop = _position(sdk, port, 1)
    assert stop - start == 1638 + 205
    emulator.tick(0.5)
    assert _position(sdk, port, 1) == stop  # it goes no further
    assert sdk.write2ByteTxRx(port, 1, 100, (-885) & 0xFFFF)[0] == COMM_SUCCESS  # and back
    emulator.tick(0.05)
    assert not closed()
    switch.close()


def test_a_late_answer_is_never_taken_for_the_next_ones():
    """The race of a late status packet, made deterministic: the emulator is held while a
    read of the model number (2 bytes) times out, every retry with it, and while a read of
    ``torque_enable`` (1 byte) is sent; then it answers all of them, in order, the late ones
    first. The SDK's own ``readRx`` took the first answer of the servo's ID: 196, the model
    number's low byte (1220 = 0x04C4). The bus takes only an answer of its read's length."""
    import re
    import threading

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
                while emulator.unread() < sent + 14:
                    time.sleep(0.001)
            reader.join(timeout=5.0)
            assert not reader.is_alive()
            assert read["value"] == emulator.servos[2].get("torque_enable") == 0
            # and the late answers are gone: the next read is the servo's own
            assert bus.read(2, 2, ADDRESS["model_number"]) == 1220
        finally:
            port.closePort()
