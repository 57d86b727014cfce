"""From plans to servos: command streams, the sim and Dynamixel backends, the XC330 emulator,
execution logs."""

from hashi_plan.execute.dynamixel import (
    BusError,
    DynamixelOptions,
    bus_rate_limit,
    execute_stream,
)
from hashi_plan.execute.emulator import XC330Emulator
from hashi_plan.execute.homing import HomingOptions
from hashi_plan.execute.report import ExecutionReport
from hashi_plan.execute.stream import ServoStream, StreamLimitError, build_stream

__all__ = [
    "BusError",
    "DynamixelOptions",
    "ExecutionReport",
    "HomingOptions",
    "ServoStream",
    "StreamLimitError",
    "XC330Emulator",
    "build_stream",
    "bus_rate_limit",
    "execute_stream",
]
