"""The ``hashi-plan`` command line.

Sub-commands register themselves through ``add_parser(subparsers)`` functions; each sets
``func`` to a handler returning the exit status. A :class:`~hashi_plan.errors.HashiPlanError`
(an unreachable target, a bad file) ends the command with one line on stderr and status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from hashi_plan import __version__
from hashi_plan.errors import HashiPlanError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    from hashi_plan.cli import (
        emulator,
        export,
        kinematics,
        plan,
        robot,
        run,
        verify,
        view,
        workspace,
    )

    parser = argparse.ArgumentParser(
        prog="hashi-plan",
        description="Planning and kinematics for the HASHI chopstick gripper.",
    )
    parser.add_argument("--version", action="version", version=f"hashi-plan {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (kinematics, workspace, plan, verify, export, run, view, emulator, robot):
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except HashiPlanError as err:
        print(f"hashi-plan {args.command}: {type(err).__name__}: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


def add_profile_option(parser: argparse.ArgumentParser) -> None:
    """The ``--profile`` option shared by every command that loads the robot."""
    from hashi_plan.robot.geometry import available_profiles, default_profile

    parser.add_argument(
        "--profile",
        choices=available_profiles(),
        default=default_profile(),
        help="robot geometry profile (default: %(default)s)",
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
