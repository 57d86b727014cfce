"""hashi-plan run: plan, verify, execute on the sim and on the (emulated) Dynamixel bus."""

from __future__ import annotations

import numpy as np

from hashi_plan.cli import main
from hashi_plan.execute import XC330Emulator
from hashi_plan.execute.log import load_log


def test_run_on_the_sim_backend_writes_a_log(tmp_path, capsys):
    log = tmp_path / "run.json"
    assert main(["run", "grape_lift", "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "verifying in MuJoCo ... PASS" in out and "peak sensor force" in out
    doc = load_log(log)
    assert doc["backend"] == "sim" and doc["outcome"]["completed"]
    goal, present = np.array(doc["goal"]), np.array(doc["present"])
    assert goal.shape == present.shape == (len(doc["t"]), 6)
    assert np.max(np.abs(goal - present)) == max(doc["outcome"]["tracking_error"])
    peak = np.array(doc["outcome"]["peak_wrench"])
    assert peak[:, 3:].max() < 0.125


def test_run_on_the_dynamixel_backend_against_the_emulator(paper_robot, tmp_path, capsys):
    layout = {s.id: s.model for s in paper_robot.servos.servos}
    log = tmp_path / "bus.json"
    with XC330Emulator(layout) as emulator:
        code = main(
            [
                "run",
                "grape_lift",
                "--backend",
                "dynamixel",
                "--port",
                emulator.port,
                "--log",
                str(log),
            ]
        )
        final = [emulator.servos[i].get("goal_position") for i in sorted(layout)]
    assert code == 0, capsys.readouterr()
    doc = load_log(log)
    assert doc["backend"] == "dynamixel" and doc["outcome"]["completed"]
    assert final == doc["goal"][-1]


def test_run_refuses_impossible_tasks_and_missing_ports(capsys):
    assert main(["run", "tuna_nigiri_lift"]) == 2
    assert "sensor torque limit allows" in capsys.readouterr().err
    assert main(["run", "grape_lift", "--backend", "dynamixel"]) == 2
    assert "--port" in capsys.readouterr().err
