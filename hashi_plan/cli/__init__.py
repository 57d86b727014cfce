"""The ``hashi-plan`` command line.

Sub-commands register themselves through ``add_parser(subparsers)`` functions; each sets
``func`` to a handler returning the exit status. Every error ends the command with one line
on stderr naming the command and what failed, and an exit status (:data:`EXIT`): 1 a failure
(a fault on the bus, a failed verification or check), 2 bad input or an impossible request (a
refused plan, an unreachable target, a bad file or path), 130 interrupted (Ctrl-C). With
``--debug`` the traceback is shown instead.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading
from collections.abc import Sequence

from hashi_plan import __version__
from hashi_plan.errors import BrowserError, BusError, HashiPlanError, SensorError

#: The exit statuses of the command line.
EXIT = {"ok": 0, "failure": 1, "bad input": 2, "interrupted": 130}

#: The compiled extensions every command loads, and those the commands that simulate load
#: too (a sub-command sets ``extensions``). A Ctrl-C during a compiled module's
#: initialisation breaks it: MuJoCo's then raises ``ImportError: initialization failed``, a
#: traceback where the user pressed Ctrl-C. So :func:`main` imports them before the command
#: runs with Ctrl-C held back, and a Ctrl-C pressed meanwhile arrives once they are loaded.
EXTENSIONS = ("casadi", "pinocchio")
SIMULATION = (*EXTENSIONS, "mujoco", "mujoco.rollout")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    from hashi_plan.cli import (
        batch,
        calibrate,
        emulator,
        export,
        kinematics,
        plan,
        robot,
        run,
        serve,
        servos,
        trials,
        verify,
        view,
        workspace,
    )

    parser = argparse.ArgumentParser(
        prog="hashi-plan",
        description="Planning and kinematics for the HASHI chopstick gripper.",
    )
    parser.add_argument("--version", action="version", version=f"hashi-plan {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error, not one line"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    commands = (kinematics, workspace, calibrate, plan, verify, export, run, servos, view, emulator)
    commands += (robot, batch, serve, trials)
    for module in commands:
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        load_extensions(getattr(args, "extensions", EXTENSIONS))
        return int(args.func(args))
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except (HashiPlanError, OSError, KeyboardInterrupt) as err:
        if args.debug:
            raise
        line, status = _explain(err)
        print(f"hashi-plan {args.command}: {line}", file=sys.stderr)
        return status


def load_extensions(names: Sequence[str]) -> None:
    """Import the compiled modules ``names`` with Ctrl-C held back: a SIGINT meanwhile is
    noted, not raised, and raised (or passed to the handler there was) once they are
    loaded.

    A handler, not a signal mask: a mask holds the signal back from this thread only, and
    the kernel hands a process's SIGINT to any thread that does not block it (the numerical
    libraries' worker threads), whose Python handler then raised it inside the import
    anyway, or lost it (seen in the ten-run series). Python runs a handler on the main
    thread between bytecodes, so noting it changes nothing in the import.
    """
    if threading.current_thread() is not threading.main_thread():  # no handlers to set
        for name in names:
            importlib.import_module(name)
        return
    pressed: list[object] = []
    previous = signal.signal(signal.SIGINT, lambda number, frame: pressed.append(frame))
    try:
        for name in names:
            importlib.import_module(name)
    finally:
        signal.signal(signal.SIGINT, previous)
    if pressed and previous is not signal.SIG_IGN:
        if callable(previous) and previous is not signal.default_int_handler:
            previous(signal.SIGINT, pressed[-1])
        else:
            raise KeyboardInterrupt


def _explain(err: BaseException) -> tuple[str, int]:
    """One line and an exit status for an error that ends a command."""
    if isinstance(err, KeyboardInterrupt):
        return "interrupted (Ctrl-C); nothing more was written", EXIT["interrupted"]
    if isinstance(err, BusError | BrowserError | SensorError):
        return str(err), EXIT["failure"]
    if isinstance(err, HashiPlanError):
        return str(err), EXIT["bad input"]
    # an OSError: a path that cannot be read or written, a serial port that cannot be opened
    if err.strerror and err.filename:
        return f"{err.strerror}: {err.filename}", EXIT["bad input"]
    return str(err) or type(err).__name__, EXIT["bad input"]


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
