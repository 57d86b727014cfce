"""``hashi-plan plan KIND`` and ``hashi-plan check``: plan a primitive to a file, re-check a file.

Every primitive plans through its registry entry
(:data:`~hashi_plan.primitives.registry.PRIMITIVES`) from an item or a task file of its kind;
what differs between them on the command line, their own options and the summary printed, is
one :class:`PlanCommand` each in :data:`COMMANDS`. A new primitive adds one there. The
registry and the planners are imported only when a command runs (``hashi-plan --help``
imports no CasADi).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
from collections.abc import Callable
from typing import Any

import numpy as np

from hashi_plan.cli.options import add_profile_option, robot_from
from hashi_plan.container import Container
from hashi_plan.errors import InputError
from hashi_plan.primitives.grasp.strategy import STRATEGIES
from hashi_plan.rack import Rack


@dataclasses.dataclass(frozen=True)
class PlanCommand:
    """One primitive's ``hashi-plan plan`` sub-command.

    Attributes:
        help, description: its help texts.
        arguments: adds its own options to its parser.
        changes: ``changes(args, options, request) -> (options, request)``: the primitive's
            options and request (beside the item) as the command line changes them (units
            converted to SI here); ``None`` values of ``args`` change nothing.
        summary: ``summary(plan, item, request) -> lines`` printed after planning.
    """

    help: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    changes: Callable[[argparse.Namespace, Any, dict], tuple[Any, dict]]
    summary: Callable[[Any, Any, dict], list[str]]


def _replace(options: Any, **changes: Any) -> Any:
    """``options`` with the changes that are not ``None``."""
    return dataclasses.replace(options, **{k: v for k, v in changes.items() if v is not None})


def _grasp_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--transport",
        action="store_true",
        default=None,
        help="the paper's protocol: lift 25 cm, three 20 cm cycles at 0.2 m/s",
    )
    parser.add_argument(
        "--rotate",
        action="store_true",
        default=None,
        help="with --transport: turn 90 degrees about Y and Z at the top",
    )
    parser.add_argument(
        "--lift", type=float, metavar="MM", help="lift height without transport [mm]"
    )
    parser.add_argument("--friction-margin", type=float, help="safety factor on friction (>= 1)")
    parser.add_argument(
        "--sensor-limit",
        choices=("range", "proof"),
        help="range (default): keep the F/T torque readings within +-125 mN m; proof: past "
        "that range (the readings saturate), up to half the load the paper's hardness test put "
        "on the sensors",
    )
    parser.add_argument(
        "--container",
        metavar="W,D,H",
        help="the item sits in a box of this inner width, depth and wall height [mm], centred "
        "on it: the approach comes from above and the sticks keep clear of the walls",
    )
    parser.add_argument(
        "--strategy",
        choices=STRATEGIES,
        help="pinch (default): the socks' friction holds it; cradle: the pinch below a round "
        "item's centre, as low as the support, the rods and the friction cone allow, its "
        "contacts' normals carrying part of the weight; orthogonal: a quarter turn, one "
        "stick's sock under it (needs --rack); lift: the quarter turn, the item resting on "
        "that stick's shaft (needs --rack); angled: the pinch at the wrist tilt within "
        "--wrist-range that squeezes least (a search of about 20 plans); auto: the first of "
        "pinch, cradle, orthogonal and lift that plans, else each one's binding limit",
    )
    parser.add_argument(
        "--wrist-range",
        type=float,
        metavar="DEG",
        help="with --strategy angled: the largest tilt the arm's wrist gives (default 90)",
    )
    parser.add_argument(
        "--line-height",
        type=float,
        metavar="MM",
        help="the grasp line's height over the support (default: through the item's centre; "
        "with --strategy cradle: the lowest that it allows)",
    )
    parser.add_argument(
        "--wrist-tilt",
        type=float,
        metavar="DEG",
        help="the arm turns the gripper about the horizontal axis across the grasp line "
        "(90: the orthogonal grasp, the line vertical, stick 0 under the item; needs --rack)",
    )
    parser.add_argument(
        "--rack",
        metavar="SLOT,HEIGHT",
        help="the item rests on two rails along x with a slot of this width between them, this "
        "high over the floor [mm]: room for a stick to pass under it",
    )
    parser.add_argument("--warm-start", metavar="PLAN", help="a previous plan of the same problem")


def _positive_mm(text: str, flag: str, names: str, count: int) -> list[float]:
    """``count`` positive numbers in mm, comma-separated, as metres.

    Raises:
        InputError: naming the flag, what it takes and the text.
    """
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != count or not all(np.isfinite(v) and v > 0 for v in values):
        raise InputError(f"{flag} takes {names} in mm as {count} positive numbers, got {text!r}")
    return [v * 1e-3 for v in values]


def parse_rack(text: str) -> Rack:
    """``--rack SLOT,HEIGHT`` [mm] as a :class:`~hashi_plan.rack.Rack` centred under the item.

    Raises:
        InputError: not two positive numbers (naming the text).
    """
    slot, height = _positive_mm(text, "--rack", "the slot's width and the rails' height", 2)
    return Rack(slot=slot, height=height)


def parse_container(text: str) -> Container:
    """``--container W,D,H`` [mm] as a :class:`~hashi_plan.container.Container` centred on the
    item (SI units).

    Raises:
        InputError: not three positive numbers (naming the text).
    """
    width, depth, height = _positive_mm(
        text, "--container", "the inner width, depth and wall height W,D,H", 3
    )
    return Container(inner=(width, depth), height=height)


def _grasp_changes(args: argparse.Namespace, options: Any, request: dict) -> tuple[Any, dict]:
    from hashi_plan.plan import load_plan

    if args.lift is not None and not (np.isfinite(args.lift) and args.lift > 0):
        raise InputError(f"--lift must be a positive height, got {args.lift:g} mm")
    if args.line_height is not None and not (
        np.isfinite(args.line_height) and args.line_height > 0
    ):
        raise InputError(f"--line-height must be a positive height, got {args.line_height:g} mm")
    if args.friction_margin is not None and not (
        np.isfinite(args.friction_margin) and args.friction_margin >= 1
    ):
        raise InputError(f"--friction-margin must be at least 1, got {args.friction_margin:g}")
    options = _replace(
        options,
        solver=args.solver,
        transport=args.transport,
        rotate=args.rotate,
        friction_margin=args.friction_margin,
        sensor_limit=args.sensor_limit,
        lift=None if args.lift is None else args.lift * 1e-3,
        container=None if args.container is None else parse_container(args.container),
        rack=None if args.rack is None else parse_rack(args.rack),
        wrist_tilt=None if args.wrist_tilt is None else np.radians(args.wrist_tilt),
        wrist_range=None if args.wrist_range is None else np.radians(args.wrist_range),
        strategy=args.strategy,
        line_height=None if args.line_height is None else args.line_height * 1e-3,
    )
    if options.rotate and not options.transport:
        raise InputError("--rotate needs --transport (the rotations happen at the top of the lift)")
    if args.lift is not None and options.transport:
        raise InputError(
            "--lift is the lift without transport (in a container: over the rim); the "
            "transport protocol lifts 250 mm"
        )
    if args.warm_start:
        request = {**request, "warm_start": load_plan(args.warm_start)}
    return options, request


def _lift_changes(args: argparse.Namespace, options: Any, request: dict) -> tuple[Any, dict]:
    if args.strategy not in (None, "lift"):
        raise InputError(f"plan lift is the lift strategy: --strategy {args.strategy} is not")
    if args.wrist_tilt is not None:
        raise InputError("a lift turns the wrist a quarter turn itself: it takes no --wrist-tilt")
    options, request = _grasp_changes(args, options, request)
    if options.rack is None:
        raise InputError(
            "a lift slides a stick under the item: it needs the item on a rack "
            "(--rack SLOT,HEIGHT, or a lift task that gives one)"
        )
    return options, request


def _grasp_summary(plan: Any, item: Any, request: dict) -> list[str]:
    squeeze, torque = plan.peak_squeeze, plan.peak_sensor_torque
    strategy = plan.options.get("strategy", "pinch")
    if strategy == "angled":
        strategy += f", wrist tilt {np.degrees(plan.options['wrist_tilt']):.1f} deg"
    return [
        f"planned {plan.kind} ({strategy}) of {item.name}: {plan.knots} knots over "
        f"{plan.t[-1]:.2f} s, "
        f"{plan.solver['name']} {plan.solver['status']} in {plan.solver['iterations']} "
        f"iterations, {plan.solver['solve_time_s'] * 1e3:.0f} ms",
        f"  peak squeeze {squeeze:.3f} N (damage {item.damage_force:g} N); peak sensor torque "
        f"{torque * 1e3:.1f} mN m (limit {plan.limits['sensor_torque'] * 1e3:g})",
    ]


def _roll_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--angle", type=float, metavar="DEG", help="turn [deg]")
    parser.add_argument("--axis", choices=("y", "z"), help="gripper-frame axis")
    parser.add_argument("--grasp", metavar="PLAN", help="start from this grasp plan's last knot")
    parser.add_argument("--duration", type=float, help="stroke time [s] (default 2)")


def _roll_changes(args: argparse.Namespace, options: Any, request: dict) -> tuple[Any, dict]:
    from hashi_plan.plan import load_plan

    options = _replace(options, duration=args.duration, solver=args.solver)
    request = dict(request)
    if args.angle is not None:
        if not (np.isfinite(args.angle) and args.angle != 0):
            raise InputError(f"--angle must be a finite, non-zero turn, got {args.angle:g} deg")
        request["angle"] = float(np.radians(args.angle))
    if args.axis is not None:
        request["axis"] = args.axis
    if args.grasp:
        request["grasp"] = load_plan(args.grasp)
    return options, request


def _roll_summary(plan: Any, item: Any, request: dict) -> list[str]:
    roll = plan.solver["roll"]
    strokes = sum(1 for a, b in itertools.pairwise(plan.phases) if b == "roll" and a != "roll")
    layout = (
        "the grasp, then the stroke; "
        if strokes == 1
        else f"{strokes} strokes, the item put down and grasped again between them; the last: "
    )
    return [
        f"planned roll of {item.name} by {np.degrees(request['angle']):g} deg about the "
        f"gripper's {request['axis']} axis: {plan.knots} knots over {plan.t[-1]:.2f} s "
        f"({layout}{roll['name']} {roll['status']} in {roll['iterations']} iterations, "
        f"{roll['solve_time_s'] * 1e3:.0f} ms)"
    ]


def _flip_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--end", choices=("place", "hold"), help="default place")
    parser.add_argument("--duration", type=float, help="turn time [s] (default 3)")
    parser.add_argument(
        "--strategy",
        choices=("auto", "line", "regrasp"),
        help="line: one grasp line; regrasp: two quarter turns, regrasped standing on its side; "
        "auto (default): line unless the item is too thin for it",
    )


def _flip_changes(args: argparse.Namespace, options: Any, request: dict) -> tuple[Any, dict]:
    options = _replace(
        options, end=args.end, duration=args.duration, strategy=args.strategy, solver=args.solver
    )
    return options, request


def _flip_summary(plan: Any, item: Any, request: dict) -> list[str]:
    flip = plan.solver["flip"]
    shift = plan.object_position[-1] - plan.object_position[0]
    how = {"line": "about one grasp line", "regrasp": "in two quarter turns with a regrasp"}
    settings = plan.options["flip"]
    return [
        f"planned flip of {item.name} ({settings['end']}, {how[settings['strategy']]}): "
        f"{plan.knots} knots over {plan.t[-1]:.2f} s; "
        f"{flip['name']} {flip['status']} in {flip['iterations']} iterations, "
        f"{flip['solve_time_s'] * 1e3:.0f} ms",
        f"  the item ends {np.linalg.norm(shift[:2]) * 1e3:.0f} mm from where it lay, "
        f"{shift[2] * 1e3:+.0f} mm in height",
    ]


#: The ``hashi-plan plan`` sub-commands, one per primitive of the registry.
def _push_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--distance", type=float, metavar="MM", help="how far [mm]")
    parser.add_argument(
        "--direction",
        type=float,
        metavar="DEG",
        help="heading of the push in the world [deg] (with --turn: the heading it starts in)",
    )
    parser.add_argument(
        "--turn",
        type=float,
        metavar="DEG",
        help="heading change of the item [deg], within +-90: both socks on its trailing face, "
        "the item on an arc whose chord is --distance",
    )
    parser.add_argument(
        "--spread",
        type=float,
        metavar="MM",
        help="with --turn: each sock's offset from the line through the centre of mass [mm]",
    )
    parser.add_argument("--duration", type=float, help="push time [s] (default 2)")


def _push_changes(args: argparse.Namespace, options: Any, request: dict) -> tuple[Any, dict]:
    if args.solver is not None:
        raise InputError(
            "a push is planned in closed form (statics and IK): --solver does not apply"
        )
    for name in ("distance", "direction", "turn", "duration", "spread"):
        value = getattr(args, name)
        if value is not None and not np.isfinite(value):
            raise InputError(f"--{name} must be a finite number, got {value:g}")
    options = _replace(
        options,
        duration=args.duration,
        direction=None if args.direction is None else float(np.radians(args.direction)),
        turn=None if args.turn is None else float(np.radians(args.turn)),
        spread=None if args.spread is None else args.spread * 1e-3,
    )
    request = dict(request)
    if args.distance is not None:
        request["distance"] = args.distance * 1e-3
    return options, request


def _push_summary(plan: Any, item: Any, request: dict) -> list[str]:
    force = float(np.max(np.linalg.norm(plan.sticks[0].contact_force, axis=1)))
    torque = plan.peak_sensor_torque
    turn = plan.options.get("turn", 0.0)
    turning = f", turning it {np.degrees(turn):g} deg" if turn else ""
    return [
        f"planned push of {item.name} by {request['distance'] * 1e3:g} mm at "
        f"{np.degrees(plan.options['direction']):g} deg{turning}: {plan.knots} knots over "
        f"{plan.t[-1]:.2f} s ({plan.solver['name']}, {plan.solver['solve_time_s'] * 1e3:.0f} ms)",
        f"  peak push {force:.3f} N (the support's sliding friction and the item's inertia); "
        f"peak sensor torque {torque * 1e3:.1f} mN m "
        f"(limit {plan.limits['sensor_torque'] * 1e3:g})",
    ]


COMMANDS: dict[str, PlanCommand] = {
    "grasp": PlanCommand(
        help="grasp an item, lift it, optionally transport it",
        description="Approach, close, squeeze and lift an item off the support with the least "
        "squeeze that friction needs, within the sensor, damage and servo limits; with "
        "--container, from inside a box, coming from above and clear of its walls.",
        arguments=_grasp_arguments,
        changes=_grasp_changes,
        summary=_grasp_summary,
    ),
    "lift": PlanCommand(
        help="lift an item off a rack on one stick's shaft, the other holding it from above",
        description="The large-object lift under: the arm turns the gripper a quarter turn "
        "and slides the lower stick in along the rack's slot until its sock is past the "
        "item's far side; the item rests on its shaft, the upper sock keeping it from "
        "rolling, and the shaft's contact loads the sensor on a shorter lever than a sock's. "
        "Needs --rack (or a lift task).",
        arguments=_grasp_arguments,
        changes=_lift_changes,
        summary=_grasp_summary,
    ),
    "roll": PlanCommand(
        help="grasp an item and roll it between the socks about an axis across the grasp",
        description="Grasp and lift the item (or start from --grasp), then turn it by rolling "
        "it between the socks with no slip: about the gripper's y axis (the tips move in "
        "opposite directions along the sticks) or z axis (in opposite horizontal directions). "
        "--angle and --axis are needed unless a roll task gives them. A turn beyond one stroke "
        "exits with status 2 and states the reachable angle.",
        arguments=_roll_arguments,
        changes=_roll_changes,
        summary=_roll_summary,
    ),
    "flip": PlanCommand(
        help="turn an item on the support upside down, and leave it there or hold it",
        description="Grasp the item where it rests and turn it 180 degrees about its grasp "
        "line while it rolls (round profiles) or pivots edge over edge (cornered ones) on the "
        "support, the arm carrying the gripper along; then release it and back off (--end "
        "place) or take it off the support and lift it (--end hold). An impossible flip exits "
        "with status 2 and names the binding limit.",
        arguments=_flip_arguments,
        changes=_flip_changes,
        summary=_flip_summary,
    ),
    "push": PlanCommand(
        help="push an item across the support by a distance with one sock",
        description="Push the item across the support by --distance along --direction, "
        "quasi-static: one sock behind it at its centre of mass, the arm carrying the gripper, "
        "the other stick clear above. A push the contact's friction, tipping, reach or the "
        "limits forbid exits with status 2 and names the binding limit.",
        arguments=_push_arguments,
        changes=_push_changes,
        summary=_push_summary,
    ),
}


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    plan = subparsers.add_parser(
        "plan",
        help="plan a manipulation primitive to a plan file",
        description="Plan a manipulation primitive and write the plan file (JSON, schema "
        "hashi-plan/1). An impossible request exits with status 2 and names the binding limit.",
    )
    kinds = plan.add_subparsers(dest="kind", metavar="KIND", required=True)
    for kind, command in COMMANDS.items():
        parser = kinds.add_parser(kind, help=command.help, description=command.description)
        source = parser.add_mutually_exclusive_group(required=True)
        source.add_argument("--item", help="item name (scenarios/items/) or item file")
        source.add_argument("--task", help=f"a {kind} task file (or a name in scenarios/tasks/)")
        parser.add_argument("-o", "--output", required=True, help="plan file to write")
        parser.add_argument(
            "--solver", choices=("ipopt", "fatrop"), help="NLP solver (default ipopt)"
        )
        command.arguments(parser)
        add_profile_option(parser)
        parser.set_defaults(func=_run_plan)

    check = subparsers.add_parser(
        "check",
        help="re-check every constraint of a plan file",
        description="Re-check every constraint of a plan file from the file alone; exits 1 and "
        "lists the violations if there are any.",
    )
    check.add_argument("plan", help="plan file")
    check.set_defaults(func=_run_check)


def _run_plan(args: argparse.Namespace) -> int:
    from hashi_plan.items import load_item
    from hashi_plan.primitives.registry import primitive
    from hashi_plan.tasks import load_task

    spec, command = primitive(args.kind), COMMANDS[args.kind]
    if args.task:
        task = load_task(args.task)
        if task.kind != args.kind:
            raise InputError(
                f"task {task.name!r} is a {task.kind} task; plan it with `hashi-plan plan "
                f"{task.kind} --task {task.name}` or run it with `hashi-plan run {task.name}`"
            )
        item, options, request = task.item, task.options, dict(task.request)
    else:
        item, options, request = load_item(args.item), spec.options(), {}
    options, request = command.changes(args, options, request)
    missing = [name for name, _ in spec.request if name not in request]
    if missing:
        flags = " and ".join(f"--{name}" for name in missing)
        raise InputError(f"plan {args.kind} needs {flags} (or a {args.kind} task that gives them)")
    plan = spec.plan(robot_from(args), item, options, **request)
    lines = command.summary(plan, item, request)
    path = plan.save(args.output)
    for line in lines:
        print(line)
    print(f"  wrote {path}")
    return 0


def _run_check(args: argparse.Namespace) -> int:
    from hashi_plan.plan import load_plan
    from hashi_plan.plan.check import check_plan

    problems = check_plan(load_plan(args.plan))
    for finding in problems:
        print(f"violation: {finding}")
    if not problems:
        print(f"{args.plan}: every constraint holds")
    return 1 if problems else 0
