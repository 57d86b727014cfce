"""One Dynamixel bus: the SDK's port and packet handler, every transaction checked and repeated
once its status packet is lost.

A status packet can be lost on a real bus (noise on the RS-485 pair, a USB frame arriving after
the SDK's packet timeout of twice its 16 ms latency timer), and a host under load can miss one
the same way. Every transaction made here is idempotent (a ping, a read, a write of a value, a
group read), so one that gets no valid status packet is repeated, up to ``retries`` more times,
before it counts as a fault. The SDK empties the receive buffer before it transmits, so a late
answer to the lost attempt cannot be taken for the next one's. An error byte in a valid status
packet is the servo's answer, not a loss, and is never repeated.
"""

from __future__ import annotations

from collections.abc import Callable

from hashi_plan.errors import BusError, InputError


class Bus:
    """The SDK's ``PortHandler`` and ``PacketHandler`` for one open port.

    Args:
        port: the open ``PortHandler``.
        sdk: its Protocol 2.0 ``PacketHandler``.
        ok: the SDK's ``COMM_SUCCESS``.
        retries: repetitions of a transaction whose status packet was lost (0: none).

    Attributes:
        repeated: transactions repeated so far (a count of lost status packets).
    """

    def __init__(self, port, sdk, ok: int, retries: int) -> None:
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise InputError(f"bus retries must be a whole number >= 0, got {retries!r}")
        self.port, self.sdk, self.ok, self.retries = port, sdk, ok, retries
        self.repeated = 0

    def describe(self, result: int) -> str:
        """The SDK's words for a communication result."""
        return self.sdk.getTxRxResult(result)

    def _repeat(self, attempt: Callable[[], tuple]) -> tuple:
        """Run ``attempt`` (returning the SDK's tuple, result second-to-last or alone) until
        its result is a success or the retries are spent; return the last tuple."""
        for tries in range(self.retries + 1):
            answer = attempt()
            result = answer if isinstance(answer, int) else answer[-2]
            if result == self.ok:
                break
            if tries < self.retries:
                self.repeated += 1
        return answer

    def ping(self, servo_id: int) -> int:
        """The model number of ``servo_id``.

        Raises:
            BusError: no valid answer, or an error in it.
        """
        number, result, error = self._repeat(lambda: self.sdk.ping(self.port, servo_id))
        if result != self.ok or error:
            raise BusError(
                f"servo {servo_id} does not answer a ping: {self.describe(result)}, error {error}"
            )
        return number

    def read(self, servo_id: int, size: int, address: int, doing: str = "") -> int:
        """Read ``size`` bytes (1, 2 or 4) at ``address``, unsigned.

        Raises:
            BusError: no valid answer; ``doing`` (e.g. ``"while homing"``) says when.
        """
        call = {1: self.sdk.read1ByteTxRx, 2: self.sdk.read2ByteTxRx, 4: self.sdk.read4ByteTxRx}
        value, result, error = self._repeat(lambda: call[size](self.port, servo_id, address))
        if result != self.ok or error:
            raise BusError(
                f"servo {servo_id}: read at address {address} failed{_when(doing)} "
                f"({self.describe(result)}, error {error})"
            )
        return value

    def write(self, servo_id: int, size: int, address: int, value: int, doing: str = "") -> None:
        """Write ``value`` (``size`` bytes: 1, 2 or 4, two's complement) at ``address``.

        Raises:
            InputError: ``value`` does not fit in ``size`` bytes.
            BusError: no valid answer, or the servo refused it.
        """
        call = {1: self.sdk.write1ByteTxRx, 2: self.sdk.write2ByteTxRx, 4: self.sdk.write4ByteTxRx}
        bits = 8 * size
        if not -(1 << (bits - 1)) <= value < (1 << bits):
            raise InputError(
                f"servo {servo_id}: {value} does not fit the {size} bytes at address {address} "
                f"(valid: {-(1 << (bits - 1))} to {(1 << bits) - 1})"
            )
        raw = value & ((1 << bits) - 1)
        result, error = self._repeat(lambda: call[size](self.port, servo_id, address, raw))
        if result != self.ok or error:
            raise BusError(
                f"servo {servo_id}: write of {value} at address {address} refused{_when(doing)} "
                f"({self.describe(result)}, error {error})"
            )

    def try_write(self, servo_id: int, size: int, address: int, value: int) -> bool:
        """:meth:`write` for stopping after a fault: ``False`` instead of an error (a servo
        that does not answer is already lost, and the others must still be stopped)."""
        try:
            self.write(servo_id, size, address, value)
        except BusError:
            return False
        return True

    def sync_read(self, reader) -> int:
        """One ``GroupSyncRead.txRxPacket`` of ``reader``; the SDK's result."""
        return self._repeat(reader.txRxPacket)


def _when(doing: str) -> str:
    return f" {doing}" if doing else ""
