"""``hashi-plan emulator``: six emulated XC330 servos and the endstop controller, on
pseudo-terminals, until Ctrl-C: a stand-in gripper for ``hashi-plan run --backend dynamixel``."""

from __future__ import annotations

import argparse
import signal


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from hashi_plan.cli import add_profile_option

    emulator = subparsers.add_parser(
        "emulator",
        help="emulate the gripper's servo bus and endstop controller on pseudo-terminals",
        description="Start emulated XC330 servos (the robot's servo layout) speaking "
        "Dynamixel Protocol 2.0 on one pseudo-terminal and the endstop controller on another, "
        "print both device paths, and serve them until interrupted.",
    )
    emulator.add_argument(
        "--homed", action="store_true", help="start as if already homed (for --homing none)"
    )
    add_profile_option(emulator)
    emulator.set_defaults(func=_emulate)


def _emulate(args: argparse.Namespace) -> int:
    from hashi_plan.execute import XC330Emulator
    from hashi_plan.robot.model import load_robot

    layout = {s.id: s.model for s in load_robot(args.profile).servos.servos}
    with XC330Emulator(layout, homed=args.homed) as emulator:
        print(f"servo bus:          {emulator.port}")
        print(f"endstop controller: {emulator.endstop_port}")
        print(
            f"try: hashi-plan run grape_lift --backend dynamixel --port {emulator.port} "
            f"--endstop-port {emulator.endstop_port}",
            flush=True,
        )
        try:
            signal.pause()  # the emulator serves from its own thread
        except KeyboardInterrupt:
            print("emulator stopped")
    return 0
