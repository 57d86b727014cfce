"""Task files and the planning command line, run as a user would."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from hashi_plan.errors import ConfigError
from hashi_plan.primitives.flip.problem import FlipOptions
from hashi_plan.primitives.registry import PRIMITIVES
from hashi_plan.primitives.roll.problem import RollOptions
from hashi_plan.tasks import load_task, tasks_dir


def _cli(*args):
    return subprocess.run(["hashi-plan", *args], capture_output=True, text=True, check=False)


def test_shipped_tasks_load_with_units_converted():
    names = sorted(p.stem for p in tasks_dir().glob("*.toml"))
    assert {"grape_lift", "sushi_roll_transport", "tuna_nigiri_lift", "grape_roll"} <= set(names)
    for name in names:
        task = load_task(name)
        assert task.kind in PRIMITIVES and task.item.mass > 0
    assert load_task("grape_lift").options.lift == pytest.approx(0.030)
    assert load_task("salmon_sashimi_rotate").options.rotate
    roll = load_task("grape_roll")  # the turn in degrees in the file, radians in the request
    assert roll.request == {"angle": pytest.approx(np.pi / 6), "axis": "z"}
    assert isinstance(roll.options, RollOptions) and roll.options.grasp.lift == pytest.approx(0.03)
    flip = load_task("sushi_roll_flip")
    assert isinstance(flip.options, FlipOptions) and flip.options.end == "place"
    assert load_task("raw_scallop_lift").options.sensor_limit == "proof"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("[options]", "[options]\nsqueeze_harder = 1"), "unknown option 'squeeze_harder'"),
        (("[options]", '[options]\nfriction_margin = "high"'), "must be float"),
        (("[options]", "[options]\ntransport = 1"), "transport = 1 must be bool"),
        (('kind = "grasp"', 'kind = "roll"'), r"a roll task needs \[roll\] angle \(rad\)"),
        (('kind = "grasp"', 'kind = "juggle"'), "kind 'juggle'; valid kinds"),
    ],
)
def test_bad_task_files(tmp_path, change, message):
    with pytest.raises(ConfigError, match="shipped tasks"):
        load_task("no_such_task")
    text = (tasks_dir() / "grape_lift.toml").read_text()
    (tmp_path / "bad.toml").write_text(text.replace(*change))
    with pytest.raises(ConfigError, match=message):
        load_task(tmp_path / "bad.toml")


def test_plan_check_and_refusal_from_the_command_line(tmp_path):
    out = tmp_path / "grape.json"
    result = _cli("plan", "grasp", "--task", "grape_lift", "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert "peak squeeze" in result.stdout
    doc = json.loads(out.read_text())
    assert doc["item"]["name"] == "grape" and doc["schema"] == "hashi-plan/1"
    lift = np.array(doc["base"]["position"])
    assert lift[-1, 2] - lift[0, 2] == pytest.approx(0.030, abs=1e-9)
    assert _cli("check", str(out)).returncode == 0
    # a refused task exits 2, says why in one line, and writes nothing
    refused = tmp_path / "tuna.json"
    result = _cli("plan", "grasp", "--task", "tuna_nigiri_lift", "-o", str(refused))
    assert result.returncode == 2 and not refused.exists()
    assert "sensor torque limit allows" in result.stderr and len(result.stderr.splitlines()) == 1
    # a tampered file fails the check with exit status 1
    doc["sticks"][1]["sensor"]["wrench"][-1][4] = 0.2
    out.write_text(json.dumps(doc))
    result = _cli("check", str(out))
    assert result.returncode == 1 and "sensor" in result.stdout


@pytest.mark.slow
def test_flip_from_the_command_line_plans_checks_verifies_and_refuses(tmp_path):
    out = tmp_path / "flip.json"
    result = _cli("plan", "flip", "--item", "sushi_roll", "--end", "hold", "-o", str(out))
    assert result.returncode == 0, result.stderr
    doc = json.loads(out.read_text())
    assert doc["kind"] == "flip" and doc["options"]["flip"]["end"] == "hold"
    assert "support_point" in doc and "acceleration" in doc["base"]
    assert _cli("check", str(out)).returncode == 0
    verified = _cli("verify", str(out))
    assert verified.returncode == 0 and "PASS" in verified.stdout
    refused = tmp_path / "sashimi.json"
    result = _cli(
        "plan", "flip", "--item", "salmon_sashimi", "--strategy", "line", "-o", str(refused)
    )
    assert result.returncode == 2 and not refused.exists()
    assert "too thin" in result.stderr and len(result.stderr.splitlines()) == 1
    result = _cli("plan", "flip", "--item", "salmon_sashimi", "--end", "hold", "-o", str(refused))
    assert result.returncode == 2 and not refused.exists()
    assert "damage limit" in result.stderr
    result = _cli("plan", "flip", "--item", "salmon_sashimi", "-o", str(refused))
    assert result.returncode == 0 and "two quarter turns" in result.stdout
    assert json.loads(refused.read_text())["options"]["flip"]["strategy"] == "regrasp"


@pytest.mark.slow
def test_every_primitive_plans_from_a_task_of_its_kind_on_the_command_line(tmp_path):
    """``plan KIND --task`` dispatches on the registry for every primitive: a roll task plans
    its turn (the task's angle and axis), the plan re-checks; a request the primitive cannot
    take, or a task of another kind, exits 2 in one line and writes nothing."""
    out = tmp_path / "roll.json"
    result = _cli("plan", "roll", "--task", "grape_roll", "-o", str(out))
    assert result.returncode == 0, result.stderr
    doc = json.loads(out.read_text())
    task = load_task("grape_roll")
    assert doc["kind"] == "roll" and doc["options"]["roll"]["angle"] == pytest.approx(
        task.request["angle"]
    )
    assert f"by {np.degrees(task.request['angle']):g} deg" in result.stdout
    assert _cli("check", str(out)).returncode == 0
    refused = tmp_path / "none.json"
    for arguments, message in (
        (("plan", "roll", "--item", "grape"), "needs --angle and --axis"),
        (("plan", "grasp", "--task", "grape_roll"), "is a roll task"),
        (("plan", "flip", "--task", "grape_lift"), "is a grasp task"),
    ):
        result = _cli(*arguments, "-o", str(refused))
        assert result.returncode == 2 and not refused.exists()
        assert message in result.stderr and len(result.stderr.splitlines()) == 1
