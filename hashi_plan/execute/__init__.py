"""From plans to servos: command streams and the XC330 bus emulator (backends come next)."""

from hashi_plan.execute.emulator import XC330Emulator
from hashi_plan.execute.stream import ServoStream, StreamLimitError, build_stream

__all__ = ["ServoStream", "StreamLimitError", "XC330Emulator", "build_stream"]
