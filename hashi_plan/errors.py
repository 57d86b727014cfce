"""The one exception hierarchy of hashi-plan.

Every error the library raises on purpose derives from :class:`HashiPlanError`. Errors caused by a
value the caller passed (a tip outside the workspace, a tick beyond a servo limit, a malformed
robot file) also derive from :class:`ValueError`, so generic code can catch them as such.

Example:
    >>> from hashi_plan.errors import LimitError
    >>> try:
    ...     robot.sticks[0].ik([0.0, 0.0, 0.5])
    ... except LimitError as err:
    ...     print(err.limit, err.value, err.lower, err.upper)
"""

from __future__ import annotations


class HashiPlanError(Exception):
    """Base class of every error raised by hashi-plan."""


class ConfigError(HashiPlanError, ValueError):
    """A robot, servo or scenario file is missing, malformed or inconsistent."""


class InputError(HashiPlanError, ValueError):
    """An argument has the wrong shape, type or a non-finite value."""


class LimitError(HashiPlanError, ValueError):
    """A value lies beyond a kinematic or hardware limit.

    Attributes:
        limit: human-readable name of the violated limit, e.g. ``"platform travel"``.
        value: the offending value, in SI units unless ``unit`` says otherwise.
        lower: the lower bound of the limit (``None`` if one-sided).
        upper: the upper bound of the limit (``None`` if one-sided).
        unit: unit of ``value``, ``lower`` and ``upper``.
        index: position of the first offending row in a vectorised call (``None`` for scalars).
        count: number of offending rows in a vectorised call.
    """

    def __init__(
        self,
        limit: str,
        value: float,
        lower: float | None,
        upper: float | None,
        unit: str,
        *,
        index: int | None = None,
        count: int = 1,
        detail: str = "",
    ) -> None:
        self.limit = limit
        self.value = float(value)
        self.lower = lower
        self.upper = upper
        self.unit = unit
        self.index = index
        self.count = count
        bounds = f"[{_fmt(lower)}, {_fmt(upper)}] {unit}"
        where = "" if index is None else f" at row {index}"
        more = "" if count <= 1 else f" ({count} rows violate it)"
        extra = f": {detail}" if detail else ""
        super().__init__(
            f"{limit} limit violated{where}: {self.value:.6g} {unit} is outside {bounds}"
            f"{more}{extra}"
        )


class TravelLimitError(LimitError):
    """The platform travel needed (or given) lies outside the leadscrew's range."""


class ServoLimitError(LimitError):
    """A pitch or yaw servo angle lies outside its software range."""


class LinkageGeometryError(LimitError):
    """The linkage cannot close: the backend point is out of the horn's reach.

    ``value`` is the squared-distance deficit of the two circles that must intersect (the
    quantity that must be non-negative), ``lower`` is 0.
    """


class ReachError(LimitError):
    """The tip is farther from the pivot axis than the stick is long."""


class TickLimitError(LimitError):
    """A Dynamixel goal position lies outside the servo's tick limits."""


class PlanningError(HashiPlanError):
    """No plan satisfies every limit, or the solver could not find one.

    Attributes:
        limit: the limit that binds (e.g. ``"sensor torque"``), or ``None`` if unknown.
        needed: what the task needs of that quantity (SI units), if known.
        allowed: what the limit allows, if known.
        status: the solver's return status, when the solver failed.
    """

    def __init__(
        self,
        message: str,
        *,
        limit: str | None = None,
        needed: float | None = None,
        allowed: float | None = None,
        status: str | None = None,
    ) -> None:
        super().__init__(message)
        self.limit = limit
        self.needed = needed
        self.allowed = allowed
        self.status = status

    def reworded(self, message: str) -> PlanningError:
        """The same refusal (limit, figures, status) with ``message`` instead: for a caller
        that knows more of the context, e.g. which stroke of a sequence failed."""
        return PlanningError(
            message, limit=self.limit, needed=self.needed, allowed=self.allowed, status=self.status
        )


class StrategyError(PlanningError):
    """Every grasp strategy ``strategy="auto"`` tried was refused.

    Attributes:
        refusals: each strategy's refusal, in the order tried.
        limit, needed, allowed: the first strategy's.
    """

    def __init__(self, message: str, refusals: dict[str, PlanningError]) -> None:
        first = next(iter(refusals.values()))
        super().__init__(message, limit=first.limit, needed=first.needed, allowed=first.allowed)
        self.refusals = dict(refusals)


class ReplanError(PlanningError):
    """A re-plan that cannot replace the plan in force (its knots are not the plan's)."""


class LoopClosureError(HashiPlanError):
    """Gauss-Newton did not close the loops (no assembly near the starting configuration)."""


class PlanFileError(ConfigError):
    """A plan file is missing, malformed, or of another schema."""


class StreamLimitError(LimitError):
    """A command stream would exceed a servo's tick or speed limit."""


class IKConvergenceError(HashiPlanError, ValueError):
    """mink did not reach a target within the tolerance (the residual is in the message)."""

    def __init__(self, message: str, *, index: int, residual: float, tolerance: float) -> None:
        super().__init__(message)
        self.index = index
        self.residual = residual
        self.tolerance = tolerance


class BusError(HashiPlanError):
    """The servo bus could not be set up or homed (no servo, wrong model, refused write, no
    endstop answer).

    Attributes:
        servo: the servo's ID, where one servo failed; ``None`` otherwise.
        phase: when (``"set-up"``, ``"homing"``, ``"moving to the start"``), once the backend
            knows it; ``None`` otherwise.
    """

    def __init__(self, message: str, *, servo: int | None = None, phase: str | None = None):
        super().__init__(message)
        self.servo = servo
        self.phase = phase


class SensorError(HashiPlanError):
    """An F/T sensor gave no sample in time (it stopped answering): a closed loop stops the
    motion, as for a servo fault."""


class BrowserError(HashiPlanError):
    """No Chromium to render a playback with, or it failed."""


def _fmt(bound: float | None) -> str:
    return "-inf" if bound is None else f"{bound:.6g}"
