"""The ``hashi-plan`` console script, run as a user would."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from hashi_plan.cli import main


def _run(*args: str) -> subprocess.CompletedProcess:
    """The installed console script, as a user runs it."""
    return subprocess.run(["hashi-plan", *args], capture_output=True, text=True, check=False)


def _json(capsys, *args: str) -> dict:
    assert main(list(args)) == 0
    return json.loads(capsys.readouterr().out)


def test_ik_json_lets_anyone_check_the_loops_from_the_output_alone(capsys):
    out = _json(capsys, "ik", "0.012", "-0.008", "0.175", "--stick", "1", "--json")
    p = {k: np.array(v) for k, v in out["points"].items()}
    g = out["geometry"]
    dist = lambda a, b: np.linalg.norm(p[a] - p[b])  # noqa: E731
    np.testing.assert_allclose(out["tip"], [0.012, -0.008, 0.175], atol=1e-12)
    np.testing.assert_allclose(p["tip"], out["tip"])
    np.testing.assert_allclose(p["pivot"], [0.0, 0.0, out["joints"]["platform"]])
    assert dist("tip", "pivot") == pytest.approx(g["l_c"], abs=1e-12)
    for horn, length in (("pitch", g["l_p"]), ("yaw", g["l_y"])):
        assert dist(f"{horn}_horn_end", f"{horn}_backend") == pytest.approx(g["l_j"], abs=1e-12)
        assert dist(f"{horn}_horn_end", f"{horn}_axis_point") == pytest.approx(length, abs=1e-12)
        assert dist(f"{horn}_backend", "pivot") == pytest.approx(length, abs=1e-12)
        assert dist(f"{horn}_axis_point", "pivot") == pytest.approx(g["servo_offset"], abs=1e-12)
        arm = p[f"{horn}_horn_end"] - p[f"{horn}_axis_point"]
        assert abs(arm @ np.array(out["axes"][horn])) < 1e-15
        # The horn angle by the right-hand rule about its axis, from the home direction -z.
        axis = np.array(out["axes"][horn])
        home = np.array([0.0, 0.0, -length])
        angle = np.arctan2(np.cross(home, arm) @ axis, home @ arm)
        assert angle == pytest.approx(out["joints"][horn], abs=1e-12)
        assert out["ticks"][horn] == round(2048 + np.degrees(angle) * 4096 / 360)
    assert out["ticks"]["linear"] == round(-out["joints"]["platform"] * 1e3 * 409.6)
    assert out["geometry"]["profile"] == "paper"


def test_fk_json_inverts_ik_json(capsys):
    ik = _json(capsys, "ik", "-0.02", "0.01", "0.18", "--json", "--profile", "as_built")
    j = ik["joints"]
    fk = _json(
        capsys,
        "fk",
        repr(j["platform"]),
        repr(j["pitch"]),
        repr(j["yaw"]),
        "--json",
        "--profile",
        "as_built",
    )
    np.testing.assert_allclose(fk["tip"], ik["tip"], atol=1e-12)
    assert fk["geometry"]["l_c"] == pytest.approx(0.168)


def test_unreachable_request_exits_2_with_one_line_naming_the_limit():
    result = _run("ik", "0.0", "0.0", "0.5")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "platform travel" in lines[0]
    result = _run("fk", "0.0", "0.5", "0.0")
    assert result.returncode == 2 and "pitch servo range" in result.stderr
    assert result.stdout == ""


def test_tables_are_human_units(capsys):
    assert main(["ik", "0.0", "0.0", "0.172"]) == 0
    out = capsys.readouterr().out
    assert "10.000 mm" in out and "deg" in out


@pytest.mark.parametrize(
    "command",
    [
        [],
        ["ik"],
        ["fk"],
        ["demo"],
        ["workspace"],
        ["robot"],
        ["robot", "build"],
        ["robot", "info"],
        ["plan"],
        ["plan", "grasp"],
        ["check"],
        ["verify"],
        ["export"],
        ["run"],
    ],
)
def test_help_on_every_sub_command(command):
    result = _run(*command, "--help")
    assert result.returncode == 0 and "usage: hashi-plan" in result.stdout


def test_demo_prints_a_round_trip_table(capsys):
    assert main(["demo"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line for line in lines if line.split()[:1] in (["0"], ["1"])]
    assert len(rows) == 10
    errors = [float(line.split()[-1]) for line in rows]
    assert max(errors) < 1e-12


def test_workspace_json_is_deterministic_and_seeded(capsys):
    a = _json(capsys, "workspace", "--samples", "300", "--seed", "3", "--json")
    b = _json(capsys, "workspace", "--samples", "300", "--seed", "3", "--json")
    c = _json(capsys, "workspace", "--samples", "300", "--seed", "4", "--json")
    assert a == b and a != c
    for stick in a["sticks"]:
        assert 0.0 < stick["reachable_fraction"] <= 1.0
        assert 0.0 < a["shared_volume"] < stick["hull_volume"]


def test_robot_build_check_passes_on_the_checked_in_files(capsys):
    assert main(["robot", "build", "--check"]) == 0
    assert main(["robot", "info", "--profile", "as_built"]) == 0
    out = capsys.readouterr().out
    assert "168.000 mm" in out
    # the sensor's ranges and its proven torque: 4.5 N at the tip of a 168 mm stick, its
    # origin 36 mm above the pivot (hashi.toml)
    assert "sensor_torque_range" in out and "125.000 mN m" in out
    assert f"{4.5 * (168 + 36):9.3f} mN m" in out
