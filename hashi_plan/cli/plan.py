"""``hashi-plan plan grasp|roll|flip`` and ``hashi-plan check``: plan to a file, re-check a file."""

from __future__ import annotations

import argparse
import dataclasses
import itertools

import numpy as np

from hashi_plan.errors import InputError


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from hashi_plan.cli import add_profile_option

    plan = subparsers.add_parser(
        "plan",
        help="plan a manipulation primitive to a plan file",
        description="Plan a manipulation primitive and write the plan file (JSON, schema "
        "hashi-plan/1). An impossible request exits with status 2 and names the binding limit.",
    )
    kinds = plan.add_subparsers(dest="kind", metavar="KIND", required=True)
    grasp = kinds.add_parser(
        "grasp",
        help="grasp an item, lift it, optionally transport it",
        description="Approach, close, squeeze and lift an item off the support with the least "
        "squeeze that friction needs, within the sensor, damage and servo limits.",
    )
    source = grasp.add_mutually_exclusive_group(required=True)
    source.add_argument("--item", help="item name (scenarios/items/) or item file")
    source.add_argument("--task", help="task file (or a name in scenarios/tasks/)")
    grasp.add_argument("-o", "--output", required=True, help="plan file to write")
    grasp.add_argument("--solver", choices=("ipopt", "fatrop"), help="NLP solver (default ipopt)")
    grasp.add_argument(
        "--transport",
        action="store_true",
        default=None,
        help="the paper's protocol: lift 25 cm, three 20 cm cycles at 0.2 m/s",
    )
    grasp.add_argument(
        "--rotate",
        action="store_true",
        default=None,
        help="with --transport: turn 90 degrees about Y and Z at the top",
    )
    grasp.add_argument(
        "--lift", type=float, metavar="MM", help="lift height without transport [mm]"
    )
    grasp.add_argument("--friction-margin", type=float, help="safety factor on friction (>= 1)")
    grasp.add_argument(
        "--sensor-limit",
        choices=("range", "proof"),
        help="range (default): keep the F/T torque readings within +-125 mN m; proof: past "
        "that range (the readings saturate), up to half the load the paper's hardness test put "
        "on the sensors",
    )
    grasp.add_argument("--warm-start", metavar="PLAN", help="a previous plan of the same problem")
    add_profile_option(grasp)
    grasp.set_defaults(func=_run_grasp)

    roll = kinds.add_parser(
        "roll",
        help="grasp an item and roll it between the socks about an axis across the grasp",
        description="Grasp and lift the item (or start from --grasp), then turn it by rolling "
        "it between the socks with no slip: about the gripper's y axis (the tips move in "
        "opposite directions along the sticks) or z axis (in opposite horizontal directions). "
        "A turn beyond one stroke exits with status 2 and states the reachable angle.",
    )
    roll.add_argument("--item", required=True, help="item name (scenarios/items/) or item file")
    roll.add_argument("--angle", type=float, required=True, metavar="DEG", help="turn [deg]")
    roll.add_argument("--axis", choices=("y", "z"), required=True, help="gripper-frame axis")
    roll.add_argument("--grasp", metavar="PLAN", help="start from this grasp plan's last knot")
    roll.add_argument("--duration", type=float, default=2.0, help="stroke time [s] (default 2)")
    roll.add_argument(
        "--solver", choices=("ipopt", "fatrop"), default="ipopt", help="NLP solver (default ipopt)"
    )
    roll.add_argument("-o", "--output", required=True, help="plan file to write")
    add_profile_option(roll)
    roll.set_defaults(func=_run_roll)

    flip = kinds.add_parser(
        "flip",
        help="turn an item on the support upside down, and leave it there or hold it",
        description="Grasp the item where it rests and turn it 180 degrees about its grasp "
        "line while it rolls (round profiles) or pivots edge over edge (cornered ones) on the "
        "support, the arm carrying the gripper along; then release it and back off (--end "
        "place) or take it off the support and lift it (--end hold). An impossible flip exits "
        "with status 2 and names the binding limit.",
    )
    flip.add_argument("--item", required=True, help="item name (scenarios/items/) or item file")
    flip.add_argument("--end", choices=("place", "hold"), default="place", help="default place")
    flip.add_argument("--duration", type=float, default=3.0, help="turn time [s] (default 3)")
    flip.add_argument(
        "--strategy",
        choices=("auto", "line", "regrasp"),
        default="auto",
        help="line: one grasp line; regrasp: two quarter turns, regrasped standing on its side; "
        "auto (default): line unless the item is too thin for it",
    )
    flip.add_argument(
        "--solver", choices=("ipopt", "fatrop"), default="ipopt", help="NLP solver (default ipopt)"
    )
    flip.add_argument("-o", "--output", required=True, help="plan file to write")
    add_profile_option(flip)
    flip.set_defaults(func=_run_flip)

    check = subparsers.add_parser(
        "check",
        help="re-check every constraint of a plan file",
        description="Re-check every constraint of a plan file from the file alone; exits 1 and "
        "lists the violations if there are any.",
    )
    check.add_argument("plan", help="plan file")
    check.set_defaults(func=_run_check)


def _run_grasp(args: argparse.Namespace) -> int:
    from hashi_plan.items import load_item
    from hashi_plan.plan import load_plan
    from hashi_plan.primitives.grasp.problem import GraspOptions
    from hashi_plan.primitives.grasp.solve import plan_grasp
    from hashi_plan.robot.model import load_robot
    from hashi_plan.tasks import load_task

    if args.task:
        task = load_task(args.task)
        if task.kind != "grasp":
            raise InputError(
                f"task {task.name!r} is a {task.kind} task; plan it with `hashi-plan plan "
                f"{task.kind}` options or run it with `hashi-plan run {task.name}`"
            )
        item, options = task.item, task.options
    else:
        item, options = load_item(args.item), GraspOptions()
    changes = {
        "solver": args.solver,
        "transport": args.transport,
        "rotate": args.rotate,
        "friction_margin": args.friction_margin,
        "sensor_limit": args.sensor_limit,
        "lift": None if args.lift is None else args.lift * 1e-3,
    }
    options = dataclasses.replace(options, **{k: v for k, v in changes.items() if v is not None})
    if options.rotate and not options.transport:
        raise InputError("--rotate needs --transport (the rotations happen at the top of the lift)")
    robot = load_robot(args.profile)
    warm = load_plan(args.warm_start) if args.warm_start else None
    plan = plan_grasp(robot, item, options, warm_start=warm)
    path = plan.save(args.output)
    squeeze = max(
        float(np.max(np.einsum("ki,ki->k", s.contact_force, s.contact_normal))) for s in plan.sticks
    )
    torque = max(float(np.max(np.abs(s.sensor_wrench[:, 3:]))) for s in plan.sticks)
    print(
        f"planned {plan.kind} of {item.name}: {plan.knots} knots over {plan.t[-1]:.2f} s, "
        f"{plan.solver['name']} {plan.solver['status']} in {plan.solver['iterations']} "
        f"iterations, {plan.solver['solve_time_s'] * 1e3:.0f} ms"
    )
    print(
        f"  peak squeeze {squeeze:.3f} N (damage {item.damage_force:g} N); peak sensor torque "
        f"{torque * 1e3:.1f} mN m (limit {plan.limits['sensor_torque'] * 1e3:g})"
    )
    print(f"  wrote {path}")
    return 0


def _run_roll(args: argparse.Namespace) -> int:
    from hashi_plan.items import load_item
    from hashi_plan.plan import load_plan
    from hashi_plan.primitives.roll.problem import RollOptions
    from hashi_plan.primitives.roll.solve import plan_roll
    from hashi_plan.robot.model import load_robot

    robot, item = load_robot(args.profile), load_item(args.item)
    grasp = load_plan(args.grasp) if args.grasp else None
    options = RollOptions(duration=args.duration, solver=args.solver)
    plan = plan_roll(robot, item, np.radians(args.angle), args.axis, grasp=grasp, options=options)
    roll = plan.solver["roll"]
    strokes = sum(1 for a, b in itertools.pairwise(plan.phases) if b == "roll" and a != "roll")
    layout = (
        "the grasp, then the stroke; "
        if strokes == 1
        else f"{strokes} strokes, the item put down and grasped again between them; the last: "
    )
    print(
        f"planned roll of {item.name} by {args.angle:g} deg about the gripper's {args.axis} "
        f"axis: {plan.knots} knots over {plan.t[-1]:.2f} s ({layout}"
        f"{roll['name']} {roll['status']} in {roll['iterations']} iterations, "
        f"{roll['solve_time_s'] * 1e3:.0f} ms)"
    )
    print(f"  wrote {plan.save(args.output)}")
    return 0


def _run_flip(args: argparse.Namespace) -> int:
    from hashi_plan.items import load_item
    from hashi_plan.primitives.flip.problem import FlipOptions
    from hashi_plan.primitives.flip.solve import plan_flip
    from hashi_plan.robot.model import load_robot

    robot, item = load_robot(args.profile), load_item(args.item)
    options = FlipOptions(
        end=args.end, duration=args.duration, strategy=args.strategy, solver=args.solver
    )
    plan = plan_flip(robot, item, options)
    flip = plan.solver["flip"]
    shift = plan.object_position[-1] - plan.object_position[0]
    how = {"line": "about one grasp line", "regrasp": "in two quarter turns with a regrasp"}
    print(
        f"planned flip of {item.name} ({args.end}, {how[plan.options['flip']['strategy']]}): "
        f"{plan.knots} knots over {plan.t[-1]:.2f} s; "
        f"{flip['name']} {flip['status']} in {flip['iterations']} iterations, "
        f"{flip['solve_time_s'] * 1e3:.0f} ms"
    )
    print(
        f"  the item ends {np.linalg.norm(shift[:2]) * 1e3:.0f} mm from where it lay, "
        f"{shift[2] * 1e3:+.0f} mm in height; wrote {plan.save(args.output)}"
    )
    return 0


def _run_check(args: argparse.Namespace) -> int:
    from hashi_plan.plan import load_plan
    from hashi_plan.plan.check import check_plan

    problems = check_plan(load_plan(args.plan))
    for line in problems:
        print(f"violation: {line}")
    if not problems:
        print(f"{args.plan}: every constraint holds")
    return 1 if problems else 0
