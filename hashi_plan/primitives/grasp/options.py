"""The grasp's options: what a caller chooses of a grasp, and their check at the edge.

:class:`GraspOptions` (a frozen dataclass, SI units) is what every primitive that starts with
a grasp holds; :func:`check_grasp_options` refuses, before anything is built, a value out of
its range with one line naming it and the range.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hashi_plan.container import Container
from hashi_plan.errors import InputError, PlanningError
from hashi_plan.rack import Rack
from hashi_plan.robot.limits import SENSOR_LIMITS

SOLVERS = ("ipopt", "fatrop")
#: The paper's protocol lifts the item 0.25 m before its transport [m].
PROTOCOL_LIFT = 0.25


@dataclass(frozen=True)
class GraspOptions:
    """Options of the grasp problem (SI units).

    Attributes:
        item_yaw: item yaw on the support [rad]; ``None`` puts its narrow side across the grasp.
        grasp_yaw: yaw of the grasp line in the world [rad] (0: along the gripper's x axis,
            between the pivots); a regrasp after a roll uses the line the roll ended on.
        support_height: world z of the support [m].
        lift: lift height without transport [m]; in a container, how far the item's bottom
            rises over the rim.
        lift_time: duration of the lift [s].
        transport: follow the paper's protocol after the lift (lift 0.25 m, three 0.20 m
            cycles at 0.2 m/s); ``rotate`` adds the 90 degree turns about Y and Z.
        rotate: add the rotation trials to the transport.
        durations: approach, close and squeeze durations [s].
        dt: knot spacing of the grasp phases [s]; motion_dt: while the base moves [s].
        friction_margin: safety factor s on every friction coefficient (>= 1). The default 2
            is what the MuJoCo verification needs for round items under the transport protocol:
            with compliant contacts the axial inertial load shifts the item toward one stick,
            and the other contact's friction drops below what a margin of 1.5 allows for.
        min_squeeze: least normal force at each contact once the item is off the support
            [N]. With the grasp line vertical (the rotation trials) the least-squeeze optimum
            would unload the upper sock and balance the item on the lower one, an unstable
            equilibrium that a round item rolls off; the squeeze from above keeps it. The
            default, 0.15 N, is the least of those tried in MuJoCo that keeps the grape and
            the sushi roll through the turn (0.05 N does not); the model has no rolling
            stability term to derive it from.
        open_distance: start this far back from the touching tip, along the normal [m].
        pre_gap: gap at the end of the approach [m].
        support_clearance: least gap between tip spheres and the support [m].
        servo_speed_margin, servo_torque_margin, platform_margin: usable fraction of the
            servo no-load speed, stall torque, and leadscrew force and speed.
        weights: ``squeeze`` and ``tangential`` [1/(N^2 s)], ``torsion`` [1/((N m)^2 s)],
            ``rate`` [s] on the stick-coordinate rates squared, ``force_rate`` [s/N^2] on
            the force rates squared (smooth force profiles).
        sensor_limit: how the plan treats the F/T sensors' torque range
            (:data:`~hashi_plan.robot.limits.SENSOR_LIMITS`). ``"range"`` (the default) keeps
            every reading within the +-125 mN m measuring range, so that the sensors can
            see the whole plan (what a plan that feeds them back, and a check of the plan on
            the hardware, need). ``"proof"`` lets the torque pass the range, the readings
            saturating, up to half the load the paper's hardness test put on the sensors: the
            raw scallop and the tuna nigiri grasp and hold in MuJoCo so. The roll and the
            flip that start from this grasp take the same; a flip so planned has dropped the
            salmon slice in MuJoCo, so beyond the range only grasps are verified.
        solver: ``"ipopt"`` or ``"fatrop"``.
        max_iterations: solver iteration limit.
        container: the container the item sits in, its floor the support; ``None``: the
            item rests on the open support. The approach then comes from above, through the
            opening.
        wrist_tilt: the arm's turn of the gripper about the horizontal axis across the grasp
            line [rad], within +-pi/2: the sticks and the grasp line tilt alike. A quarter turn
            is the orthogonal grasp: the line vertical, stick 0 under the item, which rests on
            ``rack`` so that there is room beneath it; the lower contact's normal then carries
            the weight, and friction almost nothing.
        rack: the rack the item rests on, its rails' tops the support: the lower stick slides
            in along the slot between them, under the item.
        strategy: how the gripper takes the item
            (:mod:`~hashi_plan.primitives.grasp.strategy`): ``"pinch"`` (the default, tilted
            by ``wrist_tilt``), ``"cradle"`` (the pinch below a round item's centre),
            ``"angled"`` (the pinch at the tilt the planner chooses within ``wrist_range``),
            ``"orthogonal"`` (a quarter turn, off a rack), ``"lift"`` (the quarter turn with
            the item on the lower rod) or ``"auto"`` (the first of pinch, cradle, orthogonal
            and lift that plans). A plan records the one that made it (an angled plan, with
            the tilt it chose as ``wrist_tilt``).
        line_height: the grasp line's height over the support [m]; ``None`` puts it through
            the centre of mass. Below the centre, on an item whose sides curve under it (an
            ellipsoid, a lying cylinder or capsule), the contacts' normals point up and carry
            part of the weight: the ``"cradle"`` strategy chooses the lowest line that plans.
        wrist_range: the largest tilt the arm's wrist gives the gripper [rad], in
            (0, pi/2]: the ``"angled"`` strategy
            (:mod:`~hashi_plan.primitives.grasp.angled`) searches ``[0, wrist_range]`` for
            the tilt whose plan squeezes least. The other strategies take the default.
        shelf: the lower stick carries the item on its shaft, past the item's far side
            (:class:`~hashi_plan.primitives.core.shelf.Shelf`), not on its sock: the lever
            on its sensor is shorter by the contact's distance up the rod. The ``"lift"``
            strategy sets it; it needs the quarter turn and a rack.
    """

    item_yaw: float | None = None
    grasp_yaw: float = 0.0
    support_height: float = 0.0
    lift: float = 0.03
    lift_time: float = 1.0
    transport: bool = False
    rotate: bool = False
    durations: dict[str, float] = field(
        default_factory=lambda: {"approach": 0.5, "close": 0.3, "squeeze": 0.4}
    )
    dt: float = 0.05
    motion_dt: float = 0.05
    friction_margin: float = 2.0
    min_squeeze: float = 0.15
    open_distance: float = 0.012
    pre_gap: float = 0.002
    support_clearance: float = 0.001
    servo_speed_margin: float = 0.8
    servo_torque_margin: float = 0.5
    platform_margin: float = 0.8
    weights: dict[str, float] = field(
        default_factory=lambda: {
            "squeeze": 1.0,
            "tangential": 0.1,
            "torsion": 1e3,
            "rate": 1e-2,
            "force_rate": 1e-3,
        }
    )
    sensor_limit: str = "range"
    solver: str = "ipopt"
    max_iterations: int = 500
    container: Container | None = None
    wrist_tilt: float = 0.0
    rack: Rack | None = None
    strategy: str = "pinch"
    shelf: bool = False
    line_height: float | None = None
    wrist_range: float = 0.5 * np.pi


def check_grasp_options(options: GraspOptions) -> None:
    """Refuse options the grasp problem cannot take, before anything is built.

    Raises:
        InputError: a number not finite or out of its range (naming the option, its value and
            unit, and the range).
        PlanningError: an unknown solver or sensor limit, or a friction margin below 1
            (naming the value and the valid choices or bound).
    """
    _check_grasp_numbers(options)
    if options.solver not in SOLVERS:
        raise PlanningError(f"unknown solver {options.solver!r}; valid solvers: {SOLVERS}")
    if options.friction_margin < 1.0:
        raise PlanningError(f"friction_margin must be >= 1, got {options.friction_margin}")
    if not (np.isfinite(options.wrist_tilt) and abs(options.wrist_tilt) <= 0.5 * np.pi):
        raise InputError(
            f"wrist_tilt must lie within +-90 deg, got {np.degrees(options.wrist_tilt):g} deg"
        )
    if not (np.isfinite(options.wrist_range) and 0 < options.wrist_range <= 0.5 * np.pi):
        raise InputError(
            f"wrist_range must lie in (0, 90] deg, got {np.degrees(options.wrist_range):g} deg"
        )
    if options.rack is not None and not isinstance(options.rack, Rack):
        raise InputError(f"grasp option rack must be a Rack, got {options.rack!r}")
    if options.rack is not None and options.grasp_yaw != 0.0:
        raise InputError("a rack's slot runs along world x: a grasp on it takes grasp_yaw 0")
    if options.container is not None and not isinstance(options.container, Container):
        raise InputError(f"grasp option container must be a Container, got {options.container!r}")
    if options.transport and options.container is not None:
        clear = options.container.height + options.container.margin
        if clear >= PROTOCOL_LIFT:
            raise PlanningError(
                f"the protocol's {PROTOCOL_LIFT * 1e3:.0f} mm lift leaves the item in the "
                f"container: its walls and margin stand {clear * 1e3:.1f} mm",
                limit="container wall",
            )
    if options.sensor_limit not in SENSOR_LIMITS:
        raise PlanningError(
            f"unknown sensor_limit {options.sensor_limit!r}; valid choices: {SENSOR_LIMITS}"
        )


#: The grasp's options that are lengths or times: finite and positive [m, s].
_POSITIVE = ("lift", "lift_time", "dt", "motion_dt", "open_distance")
#: Its shares of a rating: within (0, 1].
_SHARES = ("servo_speed_margin", "servo_torque_margin", "platform_margin")


def _check_grasp_numbers(options: GraspOptions) -> None:
    """The grasp's numeric options finite and in range (:func:`check_grasp_options`)."""
    units = {"lift": "m", "lift_time": "s", "dt": "s", "motion_dt": "s", "open_distance": "m"}
    for name in _POSITIVE:
        value = getattr(options, name)
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"grasp option {name} must be positive, got {value!r} {units[name]}")
    for name in _SHARES:
        value = getattr(options, name)
        if not (np.isfinite(value) and 0 < value <= 1):
            raise InputError(f"grasp option {name} must lie in (0, 1], got {value!r}")
    if not np.isfinite(options.friction_margin):
        raise InputError(
            f"friction_margin must be a finite number >= 1, got {options.friction_margin!r}"
        )
    for name in ("min_squeeze", "pre_gap", "support_clearance"):
        value = getattr(options, name)
        if not (np.isfinite(value) and value >= 0):
            raise InputError(f"grasp option {name} must be finite and >= 0, got {value!r}")
    for name in ("support_height", "grasp_yaw"):
        if not np.isfinite(getattr(options, name)):
            raise InputError(f"grasp option {name} must be finite, got {getattr(options, name)!r}")
    if options.line_height is not None and not (
        np.isfinite(options.line_height) and options.line_height > 0
    ):
        raise InputError(f"line_height must be positive or None, got {options.line_height!r} m")
    if options.item_yaw is not None and not np.isfinite(options.item_yaw):
        raise InputError(f"item_yaw must be finite or None, got {options.item_yaw!r} rad")
    for phase, value in options.durations.items():
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"grasp duration {phase!r} must be positive, got {value!r} s")
    if isinstance(options.max_iterations, bool) or not (
        isinstance(options.max_iterations, int) and options.max_iterations > 0
    ):
        raise InputError(
            f"max_iterations must be a whole number > 0, got {options.max_iterations!r}"
        )
