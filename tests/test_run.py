"""hashi-plan run: plan, verify, execute on the sim and on the (emulated) Dynamixel bus."""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import EMULATOR_LATENCY_MS, emulator_process, interruptible

from hashi_plan.cli import main
from hashi_plan.control.replan import LATENCY
from hashi_plan.errors import ConfigError
from hashi_plan.execute import XC330Emulator
from hashi_plan.execute.log import load_log
from hashi_plan.execute.stream import build_stream
from hashi_plan.viz.frames import frames_from_log
from hashi_plan.viz.plots import plot_plan

ITEMS = Path(__file__).resolve().parents[1] / "scenarios" / "items"


def test_run_on_the_sim_backend_writes_a_log(paper_robot, tmp_path, capsys):
    log = tmp_path / "run.json"
    assert main(["run", "grape_lift", "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "verifying in MuJoCo ... PASS" in out and "peak sensor force" in out
    run = load_log(log)
    assert run.backend == "sim" and run.outcome["completed"]
    assert run.goal.shape == run.present.shape == (len(run.t), 6)
    assert np.max(np.abs(run.goal - run.present)) == max(run.outcome["tracking_error"])
    peak = np.array(run.outcome["peak_wrench"])
    assert peak[:, 3:].max() < 0.125
    # played back: the item the simulation moved ends where the plan put it, and the servos
    # where the plan's last ticks put them, per servo in ticks: the leadscrews 23 ticks
    # (0.06 mm) short under the held item (their position loop's stiffness in the
    # simulation), the horns within a tick
    np.testing.assert_allclose(run.item_position[-1], run.plan.object_position[-1], atol=1e-3)
    commanded = np.concatenate([s.ticks[-1] for s in run.plan.sticks])
    allowed = np.array([25, 1, 1, 25, 1, 1])  # linear, pitch, yaw of each stick [tick]
    assert np.all(np.abs(run.present[-1] - commanded) <= allowed), run.present[-1] - commanded
    # and they decode to the commanded joints within those ticks
    joints = run.executed_joints(paper_robot).reshape(-1, 6)[-1]
    per_tick = np.array([1 / s.ticks_per_unit for s in paper_robot.servos.servos])
    expected = np.concatenate([s.joints[-1] for s in run.plan.sticks])
    assert np.all(np.abs(joints - expected) <= (allowed + 0.5) * per_tick)
    # a damaged log is refused, naming the field
    doc = json.loads(log.read_text())
    doc["goal"] = doc["goal"][:-1]
    log.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="goal has shape"):
        load_log(log)


@pytest.mark.parametrize(("task", "kind"), [("grape_roll", "roll"), ("sushi_roll_flip", "flip")])
def test_run_plans_every_primitive_a_task_names(tmp_path, capsys, task, kind):
    """A roll task and a flip task run end to end like a grasp: planned, verified in MuJoCo,
    executed on the sim; the log's plan is of the task's kind, its last knot where the
    simulated item ended."""
    log = tmp_path / "run.json"
    assert main(["run", task, "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert f"planning {kind} of" in out and "verifying in MuJoCo ... PASS" in out
    run = load_log(log)
    assert run.plan.kind == kind and run.outcome["completed"]
    np.testing.assert_allclose(run.item_position[-1], run.plan.object_position[-1], atol=3e-3)


def test_run_on_the_dynamixel_backend_against_the_emulator(paper_robot, tmp_path, capsys):
    layout = {s.id: s.model for s in paper_robot.servos.servos}
    log = tmp_path / "bus.json"
    with XC330Emulator(layout) as emulator:  # unhomed, as after power-up
        code = main(
            [
                "run",
                "grape_lift",
                "--backend",
                "dynamixel",
                "--port",
                emulator.port,
                "--endstop-port",
                emulator.endstop_port,
                "--log",
                str(log),
                "--latency",
                "100",  # the emulator's thread on a loaded host: see test_dynamixel.FAST
            ]
        )
        final = [emulator.servos[i].get("goal_position") for i in sorted(layout)]
    assert code == 0, capsys.readouterr()
    run = load_log(log)
    assert run.backend == "dynamixel" and run.outcome["completed"]
    assert final == run.goal[-1].tolist()
    assert run.wrench is None and run.item_position is None  # nothing senses them on a bus


def test_the_closed_loop_runs_on_the_sim_and_replayed_on_the_bus(paper_robot, tmp_path, capsys):
    """``--controller closed`` on the sim logs the loop's trace and the goals it pressed;
    the same task on the (emulated) servos with that log's F/T readings replayed runs the
    same loop: each period acts on the replayed sample of the period before it."""
    sim_path, bus_path = tmp_path / "sim.json", tmp_path / "bus.json"
    assert main(["run", "grape_lift", "--controller", "closed", "--log", str(sim_path)]) == 0
    assert "closed loop: 101 periods from t = 1.20 s" in capsys.readouterr().out
    sim = load_log(sim_path)
    lift = sim.plan.t[sim.plan.phases.index("lift")]
    first = int(np.searchsorted(sim.t, lift - 1e-9))
    np.testing.assert_allclose(sim.control.t, sim.t[first:], atol=1e-12)
    planned = build_stream(paper_robot, sim.plan).goal
    np.testing.assert_array_equal(sim.goal[:first], planned[:first])  # open until the lift
    layout = {s.id: s.model for s in paper_robot.servos.servos}
    with XC330Emulator(layout, homed=True) as emulator:
        code = main(
            [
                "run", "grape_lift", "--backend", "dynamixel", "--port", emulator.port,
                "--homing", "none", "--controller", "closed", "--ft-replay", str(sim_path),
                "--log", str(bus_path), "--latency", EMULATOR_LATENCY_MS,
            ]
        )  # fmt: skip
    assert code == 0, capsys.readouterr()
    bus = load_log(bus_path)
    assert bus.outcome["completed"] and bus.wrench is None
    np.testing.assert_allclose(bus.control.t, sim.control.t, atol=1e-12)
    # the log's readings are one per bus sample: period k's window holds sample k - 1's
    np.testing.assert_array_equal(bus.control.wrench, sim.wrench[first - 1 : -1])
    # played back, the gauges show what the loop measured
    frames = frames_from_log(paper_robot, bus, fps=100.0)
    row = int(np.argmin(np.abs(frames.t - bus.control.t[50])))
    # a frame at a period's start lies halfway between its window's and the next one's
    window = 0.5 * (bus.control.wrench[50] + bus.control.wrench[51])
    np.testing.assert_allclose(frames.sensor_wrench[row], window, atol=1e-9)
    # plotted, the normal-force panel carries the loop's target and estimates
    lines = {line.get_label(): line for line in plot_plan(bus.plan, bus).axes[0].get_lines()}
    np.testing.assert_array_equal(
        lines["squeeze target (closed loop)"].get_ydata(), bus.control.target
    )
    estimated = lines["stick 1 estimated"].get_ydata()
    np.testing.assert_array_equal(estimated, bus.control.normal_force[:, 1])


def _sushi_lift(folder, mass: float) -> str:
    """A task lifting a sushi roll of ``mass`` [g] 25 cm in 2 s, written in ``folder``."""
    item = (ITEMS / "sushi_roll.toml").read_text()
    (folder / f"sushi_{mass:g}.toml").write_text(
        item.replace("mass = { value = 25.0,", f"mass = {{ value = {mass:g},")
    )
    task = folder / f"lift_{mass:g}.toml"
    task.write_text(
        'schema = "hashi-task/1"\nkind = "grasp"\n'
        f'item = "sushi_{mass:g}.toml"\n'
        "[options]\n"
        'lift = { value = 250.0, unit = "mm" }\nlift_time = { value = 2.0, unit = "s" }\n'
    )
    return str(task)


@pytest.mark.slow
def test_a_replan_on_the_bus_follows_a_heavier_item_than_believed(tmp_path, capsys):
    """A 30 g sushi roll's simulated run, replayed on the (emulated) servos for a plan that
    believes it 25 g: the loop measures the 30 g within 3 % and re-plans in its process; the
    log keeps the re-plan, and its plot marks it."""
    sim_path, bus_path = tmp_path / "sim.json", tmp_path / "bus.json"
    heavy, believed = _sushi_lift(tmp_path, 30.0), _sushi_lift(tmp_path, 25.0)
    assert main(["run", heavy, "--controller", "closed", "--log", str(sim_path)]) == 0
    capsys.readouterr()
    # the emulator in a process of its own, as the servos are, and the re-plans in theirs
    with emulator_process("--homed") as (_, port):
        code = main(
            [
                "run", believed, "--backend", "dynamixel", "--port", port,
                "--homing", "none", "--controller", "replan", "--ft-replay", str(sim_path),
                "--log", str(bus_path), "--latency", EMULATOR_LATENCY_MS,
            ]
        )  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0, out
    replans = load_log(bus_path).control.replans
    assert len(replans) == 1 and replans[0].applied is not None, replans
    assert replans[0].applied >= replans[0].requested + LATENCY
    assert replans[0].mass == pytest.approx(0.030, rel=0.03)
    assert f"re-plan at t = {replans[0].requested:.2f} s (mass" in out and "followed" in out
    log = load_log(bus_path)
    lines = plot_plan(log.plan, log).axes[0].get_lines()
    marked = [line for line in lines if line.get_label() == "re-plan followed"]
    assert len(marked) == 1 and marked[0].get_xdata()[0] == replans[0].applied


def test_run_refuses_a_closed_loop_it_cannot_run(capsys):
    assert main(["run", "grape_roll", "--controller", "closed"]) == 2
    assert "needs a grasp task" in capsys.readouterr().err
    dynamixel = ["--backend", "dynamixel", "--port", "/dev/null", "--homing", "none"]
    assert main(["run", "grape_lift", *dynamixel, "--controller", "closed"]) == 2
    assert "--ft-replay LOG" in capsys.readouterr().err
    assert main(["run", "grape_lift", "--ft-replay", "x.json"]) == 2
    assert "needs --backend dynamixel --controller closed" in capsys.readouterr().err


def test_run_refuses_impossible_tasks_and_missing_ports(capsys):
    assert main(["run", "tuna_nigiri_lift"]) == 2
    assert "sensor torque limit allows" in capsys.readouterr().err
    assert main(["run", "grape_lift", "--backend", "dynamixel"]) == 2
    assert "--port" in capsys.readouterr().err
    assert main(["run", "grape_lift", "--backend", "dynamixel", "--port", "/dev/null"]) == 2
    assert "--endstop-port" in capsys.readouterr().err


#: Ctrl-C in each phase of a run on the bus: (the emulator homed at power-up, the homing
#: method, when to press it: a condition on the emulator, or a line the run prints).
CTRL_C_PHASES = {
    "verifying": (True, "none", b"verifying in MuJoCo"),
    "homing": (False, "endstop", lambda e: e.servos[1].get("operating_mode") == 16),
    "moving to the start": (
        False,  # unhomed, not homed: the leadscrews have far to go to the start
        "none",
        lambda e: e.servos[1].get("torque_enable") and e.servos[6].get("torque_enable"),
    ),
    "streaming": (True, "none", lambda e: e.sync_writes >= 10),
}


@pytest.mark.slow
@pytest.mark.parametrize("phase", list(CTRL_C_PHASES))
def test_ctrl_c_in_each_phase_stops_at_once_holds_the_servos_and_keeps_the_log(
    paper_robot, tmp_path, phase
):
    """The user's Ctrl-C: SIGINT to a `hashi-plan run` process on the bus. It exits 130
    within seconds with no traceback; on the servos (homing, the move, the stream) it leaves
    them holding (the default on_fault), sends nothing more, and keeps the log, which says
    when; while verifying, before the bus, it writes nothing."""
    homed, homing, when = CTRL_C_PHASES[phase]
    layout = {s.id: s.model for s in paper_robot.servos.servos}
    log = tmp_path / "run.json"
    with XC330Emulator(layout, homed=homed) as emulator:
        command = ["hashi-plan", "run", "grape_lift", "--backend", "dynamixel", "--port",
                   emulator.port, "--endstop-port", emulator.endstop_port, "--homing", homing,
                   "--latency", EMULATOR_LATENCY_MS, "--log", str(log)]  # fmt: skip
        process = interruptible(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        printed, deadline = b"", time.monotonic() + 120.0
        with selectors.DefaultSelector() as selector:
            selector.register(process.stdout, selectors.EVENT_READ)
            while time.monotonic() < deadline:
                reached = when(emulator) if callable(when) else when in printed
                if reached:
                    break
                if selector.select(timeout=0.001):
                    chunk = os.read(process.stdout.fileno(), 4096)
                    assert chunk or process.poll() is None, printed
                    printed += chunk
        assert time.monotonic() < deadline, f"never reached {phase}: {printed!r}"
        process.send_signal(signal.SIGINT)
        pressed = time.monotonic()
        out, err = process.communicate(timeout=60)
        stopped = time.monotonic() - pressed
        emulator.drained()
        pwm = [emulator.servos[i].get("goal_pwm") for i in emulator.linear]
        torque = [emulator.servos[i].get("torque_enable") for i in sorted(layout)]
        writes = emulator.sync_writes
    assert process.returncode == 130, (out, err)
    assert stopped < 15.0 and b"Traceback" not in err
    if phase == "verifying":
        assert not log.exists() and writes == 0
        return
    run = load_log(log)
    assert run.outcome["completed"] is False and run.outcome["fault_phase"] == phase
    assert "interrupted" in run.outcome["fault"]
    assert pwm == [0, 0] and writes == len(run.present)
    assert all(torque) if phase != "homing" else all(torque[i - 1] for i in (2, 3, 5, 6))


def test_faults_rehearsed_from_the_command_line(tmp_path):
    """`hashi-plan emulator --fault hw_error:4@30` stands in for a gripper whose servo 4
    overloads at the 30th sample: `hashi-plan run` on it stops there, exit 1, naming the
    servo and the error, and keeps the log. A malformed --fault is refused in one line."""
    bad = subprocess.run(
        ["hashi-plan", "emulator", "--fault", "smoke:4"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "unknown fault 'smoke'" in bad.stderr
    with emulator_process("--homed", "--fault", "hw_error:4@30") as (lines, port):
        assert any("hw_error on servo 4, at sample 30" in line for line in lines)
        log = tmp_path / "run.json"
        result = subprocess.run(
            ["hashi-plan", "run", "grape_lift", "--backend", "dynamixel", "--port", port,
             "--homing", "none", "--log", str(log), "--latency", EMULATOR_LATENCY_MS],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    assert result.returncode == 1, (result.stdout, result.stderr)
    text = result.stdout + result.stderr
    assert "servo 4 reports hardware error 0x20: overload" in text
    run = load_log(log)
    assert run.outcome["fault_servo"] == 4 and run.outcome["fault_sample"] >= 29


def test_a_missing_port_and_a_slow_bus_are_refused_before_planning(capsys):
    base = ["run", "grape_lift", "--backend", "dynamixel", "--homing", "none"]
    assert main([*base, "--port", "/dev/no_such_adapter"]) == 2
    out, err = capsys.readouterr()
    assert "--port /dev/no_such_adapter: no such serial device" in err and "planning" not in out
    assert main([*base, "--port", "/dev/null", "--baud", "57600"]) == 2
    out, err = capsys.readouterr()
    assert "does not fit a 57600 baud bus (at most 10 Hz" in err and "planning" not in out
    assert main([*base, "--port", "/dev/null", "--latency", "0"]) == 2
    out, err = capsys.readouterr()
    assert "--latency must be in (0, 1000] ms, got 0" in err and "planning" not in out


def test_ctrl_c_while_planning_stops_at_once_and_writes_nothing(tmp_path):
    """Ctrl-C while the grasp is built or solved (CasADi's IPOPT runs in C++, where Python's
    SIGINT handler cannot raise, and an exception in a CasADi callback is a failed solve that
    the grasp's fallback solved again): the command stops within seconds, exit 130, in one
    line, and writes no log."""
    log = tmp_path / "run.json"
    process = interruptible(
        ["hashi-plan", "run", "grape_lift", "--log", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    printed = b""
    with selectors.DefaultSelector() as selector:
        selector.register(process.stdout, selectors.EVENT_READ)
        while b"planning" not in printed:
            assert selector.select(timeout=60.0), f"nothing printed but {printed!r}"
            printed += os.read(process.stdout.fileno(), 4096)
    time.sleep(0.3)  # inside the planning: the build, the solver's setup or its iterations
    process.send_signal(signal.SIGINT)
    start = time.monotonic()
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert time.monotonic() - start < 20.0
    assert err.decode().strip() == "hashi-plan run: interrupted (Ctrl-C); nothing more was written"
    assert not log.exists()
