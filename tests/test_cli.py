"""The ``hashi-plan`` console script, run as a user would."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from conftest import interruptible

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
        # the yaw servo turns against its horn angle (README, servo directions)
        sign = {"pitch": 1, "yaw": -1}[horn]
        assert out["ticks"][horn] == round(2048 + sign * np.degrees(angle) * 4096 / 360)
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
    # every entry of the robot file that makes the profile, with its unit and provenance
    import tomllib

    from hashi_plan.robot.geometry import robots_dir

    doc = tomllib.loads((robots_dir() / "hashi.toml").read_text())
    entries = {**doc["common"], **doc["profiles"]["as_built"]}
    entries.pop("description")
    for key, entry in entries.items():
        line = next(line for line in out.splitlines() if line.split()[:1] == [key])
        assert entry["unit"] in line.split() and entry["source"][:40] in line


def test_every_error_is_one_line_and_an_exit_status(tmp_path, capsys):
    """The command line's error boundary: a refused plan and a bad path are bad input (2), a
    directory given as a plan file too, each one line naming the command and what failed and
    no class name; --debug shows the error itself."""
    from hashi_plan.errors import PlanningError

    cases = [
        (["plan", "grasp", "--item", "tuna_nigiri", "-o", str(tmp_path / "t.json")], "torque"),
        (["plan", "grasp", "--item", "grape", "-o", "/proc/none/g.json"], "/proc/none"),
        (["check", str(tmp_path)], "Is a directory"),
    ]
    for argv, what in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and err.startswith(f"hashi-plan {argv[0]}: ")
        assert what in err and "Error:" not in err
    assert not list(tmp_path.iterdir())  # nothing written, nothing half-written
    with pytest.raises(PlanningError):
        main(["--debug", *cases[0][0]])


def test_files_are_written_with_the_users_umask(tmp_path):
    """A plan file is readable as any new file of the user's is (0666 less the umask), not
    private as the temporary file it was written through."""
    import os
    import stat

    from hashi_plan._io import atomic_write_text

    old = os.umask(0o027)
    try:
        path = atomic_write_text(tmp_path / "plan.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640


def test_a_plan_written_to_a_pipe_is_written_through_it_not_renamed_over_it(tmp_path):
    """``-o /dev/null`` as root once replaced the device by a file: a path that is not a
    regular file is written in place. A named pipe stands in for the device here."""
    import os
    import stat
    import threading

    from hashi_plan._io import atomic_write_text

    pipe = tmp_path / "pipe"
    os.mkfifo(pipe)
    received: list[str] = []
    reader = threading.Thread(target=lambda: received.append(pipe.read_text()), daemon=True)
    reader.start()
    atomic_write_text(pipe, '{"plan": 1}')
    reader.join(timeout=10)
    assert received == ['{"plan": 1}']
    assert stat.S_ISFIFO(pipe.stat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]  # no temporary left


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--lift", "nan"], "--lift must be a positive height, got nan mm"),
        (["--lift", "-5"], "--lift must be a positive height, got -5 mm"),
        (["--friction-margin", "nan"], "--friction-margin must be at least 1, got nan"),
        (["--friction-margin", "0.5"], "--friction-margin must be at least 1, got 0.5"),
        (["--transport", "--lift", "40"], "--lift is the lift without transport"),
    ],
)
def test_bad_grasp_numbers_are_refused_in_the_users_units_before_planning(
    tmp_path, capsys, argv, message
):
    out = tmp_path / "plan.json"
    assert main(["plan", "grasp", "--item", "grape", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.splitlines()) == 1 and not out.exists()


def test_the_library_refuses_non_finite_grasp_options(paper_robot):
    from hashi_plan.errors import InputError
    from hashi_plan.items import load_item
    from hashi_plan.primitives.grasp.options import GraspOptions
    from hashi_plan.primitives.grasp.solve import plan_grasp

    grape = load_item("grape")
    for change, message in (
        ({"lift": float("nan")}, "lift must be positive"),
        ({"friction_margin": float("nan")}, "friction_margin must be a finite"),
        ({"min_squeeze": -0.1}, "min_squeeze must be finite and >= 0"),
        ({"servo_torque_margin": 1.5}, r"servo_torque_margin must lie in \(0, 1\]"),
        ({"durations": {"approach": 0.5, "close": 0.0, "squeeze": 0.4}}, "'close' must be"),
        ({"max_iterations": 0}, "max_iterations must be a whole number"),
    ):
        with pytest.raises(InputError, match=message):
            plan_grasp(paper_robot, grape, GraspOptions(**change))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["roll", "--item", "grape", "--angle", "30", "--axis", "z", "--duration", "1e5"],
         "has 1000001 knots; at most 600"),
        (["flip", "--item", "sushi_roll", "--duration", "1e6"], "knots; at most 600"),
        (["flip", "--item", "sushi_roll", "--duration", "nan"], "must be positive and finite"),
    ],
)  # fmt: skip
def test_unbounded_in_hand_durations_are_refused_before_any_work(tmp_path, capsys, argv, message):
    out = tmp_path / "plan.json"
    assert main(["plan", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.splitlines()) == 1 and not out.exists()


#: A process that presses Ctrl-C on itself as MuJoCo's import begins (an import hook sends
#: SIGINT when ``mujoco`` is first looked up), loading the extensions held back or not; it
#: prints whether the interrupt came, and whether MuJoCo's rollout was loaded by then.
_CTRL_C_DURING_IMPORT = """
import importlib, os, signal, sys
from hashi_plan.cli import SIMULATION, load_extensions

class Press:
    def find_spec(self, name, path=None, target=None):
        if name == "mujoco":
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, Press())
try:
    if sys.argv[1] == "held":
        load_extensions(SIMULATION)
    else:
        for name in SIMULATION:
            importlib.import_module(name)
    print("not interrupted")
except KeyboardInterrupt:
    print("interrupted", "mujoco.rollout" in sys.modules)
"""


@pytest.mark.parametrize(("how", "printed"), [("held", "interrupted True"),
                                              ("plain", "interrupted False")])  # fmt: skip
def test_a_ctrl_c_during_the_extensions_import_arrives_once_they_are_loaded(how, printed):
    """A Ctrl-C while MuJoCo is being imported breaks its compiled module's initialisation
    (``ImportError: initialization failed`` on a loaded host: the CLI's traceback that the
    ten-run test series found). Held back, it arrives after the import, which completes;
    not held back (the control), it interrupts the import. (Held back by a signal mask
    instead, the same process printed "interrupted False" 25 times in 25: the kernel handed
    the SIGINT to a thread the mask did not cover.)"""
    # SIGINT at its default, as from a terminal (a suite run in the background ignores it)
    process = interruptible(
        ["python", "-c", _CTRL_C_DURING_IMPORT, how], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    out, err = process.communicate(timeout=120)
    assert out.decode().strip() == printed, err.decode()
