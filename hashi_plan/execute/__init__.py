"""From plans to servos: command streams (execution backends come next)."""

from hashi_plan.execute.stream import ServoStream, StreamLimitError, build_stream

__all__ = ["ServoStream", "StreamLimitError", "build_stream"]
