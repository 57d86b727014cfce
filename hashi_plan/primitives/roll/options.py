"""The roll's options, and the checks that refuse a request before anything is built."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hashi_plan.errors import InputError, PlanningError
from hashi_plan.primitives.core.parameters import check_weights
from hashi_plan.primitives.core.setup import MAX_KNOTS
from hashi_plan.primitives.grasp.options import GraspOptions
from hashi_plan.primitives.roll.layout import LAYOUTS

#: The roll axes, in the gripper frame.
AXES = {"y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}
#: The names of the roll objective's weights (:attr:`RollOptions.weights`).
ROLL_WEIGHTS = ("squeeze", "tangential", "torsion", "rate", "centre")


@dataclass(frozen=True)
class RollOptions:
    """Options of the roll problem (SI units).

    Attributes:
        duration: time for the stroke [s]; dt: knot spacing [s].
        friction_margin: safety factor on the sock friction (>= 1).
        min_normal_force: least normal force at each contact while rolling [N].
        weights: ``squeeze`` and ``tangential`` [1/(N^2 s)]; ``torsion`` [1/(N^2 s)] on each
            torsion over the torsional friction length, tau / mu_t (ten times the tangential
            weight: the cooked scallop's 90 degree roll then took 75-95 IPOPT iterations, not
            180, when a false shaft limit held its stroke to 101 degrees); ``rate`` [s] on the
            stick rates squared; ``centre`` [1/(m^2 s)] on the item's drift from where it
            was held.
        grasp: options of the grasp computed when none is given.
        solver: ``"ipopt"`` or ``"fatrop"``; each gets the variables in the layout it needs
            (:mod:`hashi_plan.primitives.roll.layout`), the rows are the same.
        max_strokes: most strokes a turn about z beyond one stroke may take (put down and
            grasped again between strokes); 1 refuses such turns instead.
        put_down: after the turn, set the item down where it is and let go (about z only,
            where the contacts stay level): the last stroke ends inside the put-down grasp's
            rows, and the plan goes on with that grasp played backwards (lower, release,
            open, retreat). A grasp, a roll and a put-down in one plan.
        max_iterations: solver iteration limit.
        max_tip_speed: fastest a tip may move in the gripper frame [m/s]. The rows hold at
            the knots only; between them the servo stream interpolates the joints linearly,
            which takes a tip off its planned path by about d^2 / (8 rho) for a step d
            (rho = 0.11 m measured). Unbounded, strokes near their reach carried the item
            around at 0.5 m/s (49 mm steps, 2.7 mm off the path between knots, ten times the
            squeeze's dent) and dropped it in MuJoCo; strokes that held moved the tips at
            26-39 mm/s (the cooked scallop's 90 and 135 degrees). At 0.05 m/s and 0.1 s knots
            a tip is 28 um off its path at most.
        max_drill_rate: fastest the socks may spin together about the line through the
            contacts, relative to the item [rad/s]
            (:func:`~hashi_plan.primitives.roll.template.common_spin`). Each sock's
            torsional friction drags the item about its normal as the sock spins; rods swung
            apart (a roll about z) drill the two contacts in opposite senses and the drags
            cancel, but a common spin turns the item with the rods about the line, which no
            point contact resists. Unbounded, the grape's 60 degrees about y turned both rods
            10 degrees about that line (0.09 rad/s on average), and MuJoCo's grape followed
            them and ended 11.4 degrees off the plan; bounded, that stroke is refused (reach
            56 degrees) and 56 holds (0.9 degrees). 0.05 rad/s, at most 5.7 degrees over a
            2 s stroke: at 0.03 the grape's 60 degrees about z plans to its sensor torque
            limit and reads 3 % over in MuJoCo; at 0.05 it holds (4.4 degrees off).
        sensor_margin: share of each sensor limit (force and torque, per axis) the stroke
            keeps clear of. A stroke near its reach rides the torque limit for many knots,
            and MuJoCo's filtered sensors, which see the dynamics the planner leaves out, read
            above the planned wrench there: the cooked scallop's 154.5 degrees about z (reach
            155.5), planned to the limit, read 2 % over it, and planned 2 % inside, 0.8 %
            over; 4 % inside, it holds. Far from the reach the wrenches stay well inside.
        max_turn_rate: fastest the item may turn [rad/s], the peak of the minimum-jerk law,
            ``15/8 angle / duration``: a longer turn takes more strokes (about z) or is
            refused (:func:`largest_stroke`). The cooked scallop's 157 degrees in one 2 s
            stroke (2.6 rad/s) ended 10.5 degrees off the plan in MuJoCo (and 12.5 with the
            common spin bounded to 0.02 rad/s), in 3 s 5.6; its 135 degrees (2.2 rad/s) end
            4.2 off in 2 s and in 3 s alike.
    """

    duration: float = 2.0
    dt: float = 0.1
    friction_margin: float = 2.0
    min_normal_force: float = 0.05
    weights: dict[str, float] = field(
        default_factory=lambda: {
            "squeeze": 1.0,
            "tangential": 0.1,
            "torsion": 1.0,
            "rate": 1e-2,
            "centre": 1e3,
        }
    )
    grasp: GraspOptions = field(default_factory=GraspOptions)
    solver: str = "ipopt"
    max_iterations: int = 300
    max_strokes: int = 4
    put_down: bool = False
    max_tip_speed: float = 0.05
    max_drill_rate: float = 0.05
    sensor_margin: float = 0.04
    max_turn_rate: float = 2.3


def largest_stroke(options: RollOptions) -> float:
    """The largest turn [rad] one stroke of ``options.duration`` may take at
    ``options.max_turn_rate`` (the minimum-jerk law peaks at 15/8 of the mean rate)."""
    return options.max_turn_rate * options.duration * 8.0 / 15.0


def check_roll_options(options: RollOptions) -> None:
    """Refuse options no roll can be built with.

    Raises:
        InputError: a friction margin below 1, a non-positive duration or knot spacing, an
            unknown solver (naming the valid ones), or a grasp in a container, off a rack,
            tilted or of another strategy than the pinch.
    """
    grasp = options.grasp
    if grasp.container is not None or grasp.rack is not None:
        raise InputError(
            "a roll starts from an open-air grasp: a container or a rack is planned for grasps only"
        )
    if grasp.line_height is not None:
        raise InputError(
            f"a roll places its grasp lines itself: its grasp takes no line_height "
            f"(got {grasp.line_height * 1e3:g} mm)"
        )
    if grasp.wrist_tilt != 0.0 or grasp.strategy != "pinch" or grasp.shelf:
        raise InputError(
            f"a roll starts from a level pinch: its grasp takes no wrist tilt or strategy "
            f"{grasp.strategy!r}"
        )
    if options.friction_margin < 1.0 or options.duration <= 0 or options.dt <= 0:
        raise InputError(
            f"friction_margin must be >= 1, duration and dt positive; got "
            f"{options.friction_margin}, {options.duration} s and {options.dt} s"
        )
    if not (np.isfinite(options.duration) and np.isfinite(options.dt)):
        raise InputError(
            f"roll duration and dt must be finite, got {options.duration!r} s and {options.dt!r} s"
        )
    if options.duration / options.dt + 1 > MAX_KNOTS:
        raise InputError(
            f"a {options.duration:g} s stroke at {options.dt:g} s knots has "
            f"{options.duration / options.dt + 1:.0f} knots; at most {MAX_KNOTS}"
        )
    if options.solver not in LAYOUTS:
        raise InputError(f"unknown roll solver {options.solver!r}; valid: {tuple(LAYOUTS)}")
    if not (np.isfinite(options.max_tip_speed) and options.max_tip_speed > 0):
        raise InputError(f"max_tip_speed must be positive, got {options.max_tip_speed!r} m/s")
    if not (np.isfinite(options.max_drill_rate) and options.max_drill_rate > 0):
        raise InputError(f"max_drill_rate must be positive, got {options.max_drill_rate!r} rad/s")
    if not (np.isfinite(options.max_turn_rate) and options.max_turn_rate > 0):
        raise InputError(f"max_turn_rate must be positive, got {options.max_turn_rate!r} rad/s")
    check_weights("roll", options.weights, ROLL_WEIGHTS)
    if not (np.isfinite(options.sensor_margin) and 0.0 <= options.sensor_margin < 1.0):
        raise InputError(
            f"sensor_margin must lie in [0, 1) (a share of the sensor limits), got "
            f"{options.sensor_margin!r}"
        )


def check_roll_request(angle: float, axis: str, options: RollOptions) -> None:
    """Refuse a non-finite or zero angle, and a put-down after a turn about y.

    Raises:
        InputError: the angle, or ``put_down`` about y (the contacts end at two heights, so
            no grasp along the line between them rests the item on the support).
    """
    if options.put_down and axis != "z":
        raise InputError(
            f"put_down needs a turn about z (the contacts stay level); got axis {axis!r}"
        )
    if not np.isfinite(angle) or abs(angle) < 1e-9:
        raise InputError(f"roll angle must be a finite non-zero angle, got {angle!r} rad")
    if abs(angle) > 2 * np.pi:
        raise PlanningError(
            f"a roll of {np.degrees(angle):.0f} deg is more than a full turn", limit="angle"
        )
