"""From plans to servos: command streams, the XC330 bus emulator, the Dynamixel backend."""

from hashi_plan.execute.dynamixel import (
    BusError,
    DynamixelOptions,
    ExecutionReport,
    bus_rate_limit,
    execute_stream,
)
from hashi_plan.execute.emulator import XC330Emulator
from hashi_plan.execute.stream import ServoStream, StreamLimitError, build_stream

__all__ = [
    "BusError",
    "DynamixelOptions",
    "ExecutionReport",
    "ServoStream",
    "StreamLimitError",
    "XC330Emulator",
    "build_stream",
    "bus_rate_limit",
    "execute_stream",
]
