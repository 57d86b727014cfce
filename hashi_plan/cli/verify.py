"""``hashi-plan verify``: run a plan open-loop in MuJoCo and judge it."""

from __future__ import annotations

import argparse

import numpy as np

from hashi_plan.cli import SIMULATION
from hashi_plan.cli.options import add_profile_option, profile_of, robot_from


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    verify = subparsers.add_parser(
        "verify",
        help="execute a plan open-loop in MuJoCo and judge it",
        description="Execute a plan's servo commands open-loop in MuJoCo (loop-closed gripper on "
        "the planned arm motion, the item as a free body, the support plane, rate- and "
        "torque-limited position servos, simulated F/T sensors). Exits 0 if the item was not "
        "dropped, its final pose is within tolerance and the sensor wrench within limits.",
    )
    verify.add_argument("plan", help="plan file")
    verify.add_argument(
        "--position-tolerance",
        type=float,
        metavar="MM",
        help="final position error allowed [mm] (default 10 for a flip, else 5)",
    )
    verify.add_argument(
        "--orientation-tolerance",
        type=float,
        metavar="DEG",
        help="final orientation error allowed [deg] (default 20 for a flip, else 10)",
    )
    verify.add_argument(
        "--sensor-tolerance",
        type=float,
        default=0.5,
        metavar="COUNTS",
        help="filtered F/T reading allowed beyond a limit, in counts of the 10-bit sensor "
        "(default 0.5: the least excess the sensor resolves)",
    )
    add_profile_option(verify)
    verify.set_defaults(func=_run, extensions=SIMULATION)  # it steps MuJoCo


def _run(args: argparse.Namespace) -> int:
    from hashi_plan.errors import InputError
    from hashi_plan.plan import load_plan
    from hashi_plan.primitives.core.plan_record import calibration_record
    from hashi_plan.verify.simulate import VerifyOptions, verify_plan

    plan = load_plan(args.plan)
    if plan.geometry.get("profile") != profile_of(args):
        raise InputError(
            f"the plan was made for profile {plan.geometry.get('profile')!r}; "
            f"pass --profile {plan.geometry.get('profile')}"
        )
    robot = robot_from(args)
    if plan.geometry.get("calibration") != calibration_record(robot):
        made = plan.geometry.get("calibration")
        what = (
            "with a calibration of "
            + ", ".join(
                f"stick {stick} (fitted {fit.get('date', '?')} on data sha256 "
                f"{str(fit.get('data_sha256', ''))[:12]})"
                for stick, fit in made.items()
            )
            if made
            else "without a calibration"
        )
        raise InputError(f"the plan was made {what}; pass that --calibration (or none)")
    options = VerifyOptions(
        position_tolerance=None
        if args.position_tolerance is None
        else args.position_tolerance * 1e-3,
        orientation_tolerance=(
            None if args.orientation_tolerance is None else np.radians(args.orientation_tolerance)
        ),
        sensor_tolerance=args.sensor_tolerance,
    )
    result = verify_plan(robot, plan, options)
    force, torque = result.wrench_limits
    force_allowed, torque_allowed = result.wrench_allowed
    print(
        f"{args.plan}: {'PASS' if result.passed else 'FAIL'} ({plan.item.get('name')}, "
        f"{plan.t[-1]:.2f} s simulated open-loop in MuJoCo)"
    )
    print(
        f"  dropped: {'yes' if result.dropped else 'no'}; final position error "
        f"{result.position_error * 1e3:.2f} mm, orientation error "
        f"{np.degrees(result.orientation_error):.2f} deg"
    )
    for k in (0, 1):
        peak = result.peak_wrench[k]
        print(
            f"  stick {k} peak sensor force {peak[:3].max():.3f} N (limit {force:g}, "
            f"allowed {force_allowed:.3f}), torque {peak[3:].max() * 1e3:.3f} mN m "
            f"(limit {torque * 1e3:g}, allowed {torque_allowed * 1e3:.2f})"
        )
    for reason in result.reasons:
        print(f"  failed: {reason}")
    return 0 if result.passed else 1
