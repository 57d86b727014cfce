"""``hashi-plan run``: plan a task, verify it in MuJoCo, execute it, report."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time

from hashi_plan.cli import EXIT, SIMULATION
from hashi_plan.cli.options import add_profile_option, robot_from
from hashi_plan.errors import BusError, InputError


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    run = subparsers.add_parser(
        "run",
        help="plan a task, verify it in MuJoCo, execute it (sim by default)",
        description="Plan a task file, verify the plan open-loop in MuJoCo, then execute its "
        "servo stream on the simulation (default) or on Dynamixel servos. A plan that fails "
        "verification is not executed (exit 1).",
    )
    run.add_argument("task", help="task file, or a name in scenarios/tasks/")
    run.add_argument("--backend", choices=("sim", "dynamixel"), default="sim")
    run.add_argument("--port", help="serial port of the Dynamixel bus (e.g. /dev/ttyUSB0)")
    run.add_argument("--baud", type=int, default=1_000_000, help="bus baud rate (default 1e6)")
    run.add_argument(
        "--latency",
        type=float,
        default=16.0,
        metavar="MS",
        help="the adapter's USB latency allowance per status packet (default 16: the U2D2's "
        "latency timer); more for a slow hub or a loaded host",
    )
    run.add_argument(
        "--homing",
        choices=("endstop", "current", "none"),
        default="endstop",
        help="how the leadscrews are homed on the dynamixel backend: the endstop switches "
        "(needs --endstop-port), the stall current at the mechanical stop, or not at all "
        "(default: endstop)",
    )
    run.add_argument("--endstop-port", help="serial port of the endstop controller")
    run.add_argument("--rate", type=float, default=100.0, help="bus sample rate [Hz] (default 100)")
    run.add_argument("--log", metavar="FILE", help="write the execution log (JSON)")
    run.add_argument(
        "--ik",
        choices=("closed_form", "mink"),
        default="closed_form",
        help="mink: before executing, cross-check the plan's servo goals with mink's IK on the "
        "loop-closed MuJoCo model; more than one tick apart on any servo stops the run "
        "(default closed_form: the plan's own, no cross-check)",
    )
    run.add_argument(
        "--controller",
        choices=("open", "closed", "replan"),
        default="open",
        help="closed: the squeeze controller on the F/T sensors in the loop from the lift on "
        "(grasp tasks; docs/control.md); replan: the same, re-planning the rest of the motion "
        "when its estimates of the item's mass or friction move the belief; default open: "
        "the stream as planned",
    )
    run.add_argument(
        "--ft-replay",
        metavar="LOG",
        help="with --backend dynamixel --controller closed|replan: replay the F/T readings of an "
        "execution log (a simulated run's); no driver for the HEX12 sensors is included",
    )
    add_profile_option(run)
    run.set_defaults(func=_run, extensions=SIMULATION)  # it steps MuJoCo


def _step(text: str):
    print(f"{text} ...", end=" ", flush=True)
    return time.perf_counter()


def _run(args: argparse.Namespace) -> int:
    from hashi_plan.execute import build_stream
    from hashi_plan.sim.run import sim_report
    from hashi_plan.tasks import load_task
    from hashi_plan.verify import VerifyOptions, verify_plan

    if args.backend == "dynamixel" and not args.port:
        raise InputError("--backend dynamixel needs --port (the U2D2's serial device)")
    if args.backend == "dynamixel" and args.homing == "endstop" and not args.endstop_port:
        raise InputError(
            "--homing endstop needs --endstop-port (the endstop controller's serial device); "
            "or use --homing current, or --homing none if the axes are already homed"
        )
    if args.backend == "dynamixel":
        _check_bus(args)  # before planning: a wrong port or a slow bus is known now
    robot = robot_from(args)
    task = load_task(args.task)
    replay = _check_controller(args, task)
    start = _step(f"planning {task.kind} of {task.item.name}")
    plan = task.plan(robot)
    print(f"done ({time.perf_counter() - start:.1f} s, {plan.knots} knots)")
    stream = build_stream(robot, plan, args.rate)  # the one stream verified and executed
    start = _step("verifying in MuJoCo")
    verdict = verify_plan(robot, plan, VerifyOptions(bus_rate=args.rate), stream=stream)
    print(f"{'PASS' if verdict.passed else 'FAIL'} ({time.perf_counter() - start:.1f} s)")
    if not verdict.passed:
        for reason in verdict.reasons:
            print(f"  {reason}")
        print("not executed: the plan failed verification")
        return 1
    if args.ik == "mink" and not _ik_agrees(robot, plan):
        return 1
    if args.backend == "sim" and args.controller != "open":
        start = _step(
            f"executing on sim, closed loop{', re-planning' * (args.controller == 'replan')}"
        )
        report = _run_sim_closed(robot, task, plan, stream, args.controller == "replan")
        print(f"done ({time.perf_counter() - start:.1f} s)")
    elif args.backend == "sim":
        start = _step("executing on sim")
        # The verification ran this very stream in the same simulation: that run is the
        # execution (the simulation is deterministic), so it is not repeated.
        report = sim_report(robot, stream, verdict.run)
        print("done (the verification's run of this stream)")
    else:
        report = _execute_on_servos(robot, task, plan, stream, args, replay)
    tracking = report.tracking_error.tolist()
    print(f"  tracking error per servo {tracking} ticks (ids {list(stream.ids)})")
    if report.repeated:
        print(f"  {report.repeated} bus transaction(s) repeated after a lost status packet")
    if report.peak_wrench is not None:
        peak = report.peak_wrench
        print(
            f"  peak sensor force {peak[:, :3].max():.3f} N, torque {peak[:, 3:].max() * 1e3:.1f} "
            f"mN m (limits {plan.limits['sensor_force']:g} N, "
            f"{plan.limits['sensor_torque'] * 1e3:g} mN m)"
        )
    if report.control is not None:
        _print_control(report.control)
    if not report.completed:
        where = "" if report.fault_sample is None else f" at sample {report.fault_sample}"
        print(f"  {report.fault}{where}", file=sys.stderr)
    if args.log:
        print(f"  wrote {_log(args.backend, task.name, stream, report, plan).save(args.log)}")
    if report.interrupted:
        return EXIT["interrupted"]
    return EXIT["ok"] if report.completed else EXIT["failure"]


def _execute_on_servos(robot, task, plan, stream, args: argparse.Namespace, replay):
    """Run ``stream`` on the Dynamixel bus (with the closed loop on ``replay``'s readings,
    and a re-planner, where asked), printing its progress; the report, whatever ended it."""
    from hashi_plan.execute.report import ExecutionReport

    print(
        f"executing on dynamixel at {args.port}: homing ({args.homing}), then "
        f"{len(stream.t)} samples at {stream.rate:g} Hz",
        flush=True,
    )
    start = time.perf_counter()
    with _replanner(args, task, plan) as replanner:
        try:
            loop = _loop(robot, task, plan, replay, replanner)
            report = _run_dynamixel(robot, stream, args, loop)
        except BusError as err:  # before the first sample: still a run, with its log
            phase = err.phase or "set-up"
            report = ExecutionReport.stopped_before_stream(stream.ids, str(err), phase, err.servo)
    print(f"  {'done' if report.completed else 'FAULT'} ({time.perf_counter() - start:.1f} s)")
    return report


def _log(backend: str, task: str, stream, report, plan):
    """The execution log of a run (whatever ended it)."""
    from hashi_plan.execute.log import ExecutionLog

    goal = stream.goal
    if report.commanded is not None:  # the closed loop's goals where it wrote them
        goal = goal.copy()
        goal[: len(report.commanded)] = report.commanded
    return ExecutionLog(
        backend=backend,
        task=task,
        rate=stream.rate,
        ids=stream.ids,
        t=stream.t,
        goal=goal,
        present=report.present,
        outcome=report.outcome(),
        plan=plan,
        wrench=report.wrench,
        item_position=report.item_position,
        item_quaternion=report.item_quaternion,
        control=report.control,
    )


def _check_controller(args: argparse.Namespace, task):
    """Refuse a closed loop the run cannot have, before anything is planned; the replayed
    F/T source, if any.

    Raises:
        InputError: a closed loop on a task without a grasp's lift, on the servos with no
            F/T source, or a replay without the closed loop.
        ConfigError: a replay log that cannot be read.
    """
    from hashi_plan.execute.log import replay_log

    if args.ft_replay and not (args.controller != "open" and args.backend == "dynamixel"):
        raise InputError(
            "--ft-replay feeds the closed loop on the servos: it needs --backend dynamixel "
            "--controller closed or replan (the simulation has its own sensors)"
        )
    if args.controller == "open":
        return None
    if task.kind != "grasp":
        raise InputError(
            f"--controller {args.controller} needs a grasp task (its lift is where the loop "
            f"starts); "
            f"{task.name} is a {task.kind}"
        )
    if args.backend == "dynamixel" and not args.ft_replay:
        raise InputError(
            f"--controller {args.controller} on the servos needs F/T readings: no driver for "
            "the HEX12 sensors is included (docs/control.md says what one provides); "
            "--ft-replay LOG replays a simulated run's"
        )
    return replay_log(args.ft_replay) if args.ft_replay else None


def _loop(robot, task, plan, source, replanner=None):
    """The closed loop of ``plan`` on ``source`` (re-planning with ``replanner``), or
    ``None`` (open loop)."""
    from hashi_plan.control.loop import SqueezeLoop, squeeze_ceiling

    if source is None:
        return None
    ceiling = squeeze_ceiling(robot, task.item, task.options)
    return SqueezeLoop(robot, plan, source, ceiling=ceiling, replanner=replanner)


@contextlib.contextmanager
def _replanner(args: argparse.Namespace, task, plan):
    """For ``--controller replan`` on the servos: a replanner in a process of its own, with a
    robot and planner of its own (the loop's period then shares no interpreter with a
    solve), prepared before the motion; ``None`` otherwise. The process ends on the way
    out."""
    from hashi_plan.control.replan import Replanner
    from hashi_plan.control.replan_process import ReplanProcess
    from hashi_plan.planner import Planner

    if args.controller != "replan":
        yield None
        return
    planner = Planner(robot_from(args))  # what the worker rebuilds its own from
    with ReplanProcess(planner) as executor:
        replanner = Replanner(planner, task.item, task.options, plan,
                              executor=executor, rate=args.rate)  # fmt: skip
        try:
            start = _step("  preparing the re-planner")
            replanner.prepare()
            print(f"done ({time.perf_counter() - start:.1f} s)")
            yield replanner
        finally:  # the run has ended (or Ctrl-C): a solve in flight stops, the worker ends
            replanner.cancel()


def _run_sim_closed(robot, task, plan, stream, replan: bool = False):
    """The closed loop in the simulation, on the item as the task describes it (its own
    sensors: 1 kHz, whole counts, noise of seed 0), re-planning inline if ``replan``."""
    import dataclasses

    from hashi_plan.control.loop import squeeze_ceiling
    from hashi_plan.control.replan import Replanner
    from hashi_plan.control.sensor import SensorModel
    from hashi_plan.planner import Planner
    from hashi_plan.sim.run import sim_report
    from hashi_plan.trials.closed import closed_loop_run
    from hashi_plan.trials.draws import TrialDraw

    ceiling = squeeze_ceiling(robot, task.item, task.options)
    replanner = Replanner(Planner(robot), task.item, task.options, plan) if replan else None
    closed = closed_loop_run(robot, plan, stream, TrialDraw(), ceiling=ceiling,
                             sensor=SensorModel(), replanner=replanner)  # fmt: skip
    report = sim_report(robot, stream, closed.sim, closed.commanded)
    return dataclasses.replace(report, control=closed.trace)


def _print_control(trace) -> None:
    """One line of what the closed loop did."""
    import numpy as np

    if len(trace.t) == 0:
        print("  closed loop: no period controlled (stopped before the lift)")
        return
    print(
        f"  closed loop: {len(trace.t)} periods from t = {trace.t[0]:.2f} s, squeeze target "
        f"up to {trace.target.max():.3f} N, press up to {trace.press.max() * 1e3:.2f} mm, "
        f"friction use up to {np.max(trace.friction_use):.2f}; compute per period p50 "
        f"{np.percentile(trace.loop_ms, 50):.2f} ms, p99 {np.percentile(trace.loop_ms, 99):.2f} ms"
    )
    for replan in trace.replans:
        what = (
            f"followed from t = {replan.applied:.2f} s, squeeze {replan.squeeze:.3f} N"
            if replan.applied is not None
            else f"refused: {replan.reason}"
        )
        print(
            f"  re-plan at t = {replan.requested:.2f} s (mass {replan.mass * 1e3:.1f} g, "
            f"friction {replan.friction:.3f}, margin {replan.margin:g}; "
            f"{replan.solve_s:.2f} s): {what}"
        )


#: How far mink's goal ticks may lie from the closed form's and the run go on: a tick is the
#: servos' resolution, and the two solve to 1e-8 m of the same tips.
IK_TICKS = 1


def _ik_agrees(robot, plan) -> bool:
    """Cross-check the plan's goal ticks with mink's IK; say how far apart they are."""
    from hashi_plan.ik.cross_check import cross_check_ik

    start = _step("cross-checking the IK with mink")
    check = cross_check_ik(robot, plan)
    agrees = check.worst <= IK_TICKS
    print(
        f"{'agrees' if agrees else 'DISAGREES'}: at most {check.worst} tick(s) apart, per servo "
        f"{list(check.ticks)}, at knot {check.knot} ({time.perf_counter() - start:.1f} s)"
    )
    if not agrees:
        print(f"not executed: mink's IK differs by more than {IK_TICKS} tick from the plan's")
    return agrees


def _check_bus(args: argparse.Namespace) -> None:
    """Refuse a serial device that does not exist and a rate the bus cannot carry, before
    anything is planned.

    Raises:
        InputError: naming the device, or the rate, the baud and the highest rate it allows.
    """
    from hashi_plan.execute.dynamixel import bus_rate_limit

    for flag, device in (("--port", args.port), ("--endstop-port", args.endstop_port)):
        if device and not os.path.exists(device):
            raise InputError(f"{flag} {device}: no such serial device")
    if not (math.isfinite(args.latency) and 0 < args.latency <= 1000):
        raise InputError(f"--latency must be in (0, 1000] ms, got {args.latency:g}")
    limit = bus_rate_limit(args.baud)
    if args.rate > limit:
        raise InputError(
            f"--rate {args.rate:g} Hz does not fit a {args.baud} baud bus (at most "
            f"{limit:.0f} Hz for six servos' write and read-back)"
        )


def _run_dynamixel(robot, stream, args, loop=None):
    from tqdm import tqdm

    from hashi_plan.execute import DynamixelOptions, HomingOptions, execute_stream

    homing = HomingOptions(method=args.homing, endstop_port=args.endstop_port)
    options = DynamixelOptions(homing=homing, baud=args.baud, latency=args.latency * 1e-3)
    # on stderr, and only on a terminal (disable=None): logs and pipes get the report alone
    with tqdm(total=len(stream.t), unit="sample", disable=None, leave=False) as bar:
        report = execute_stream(
            robot,
            stream,
            args.port,
            options,
            progress=lambda done, _: bar.update(done - bar.n),
            loop=loop,
        )
    return report
