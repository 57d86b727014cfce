"""The robot description file: profiles, units, provenance, validation."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from hashi_plan.errors import ConfigError
from hashi_plan.kinematics import joint_limits
from hashi_plan.robot.geometry import available_profiles, load_geometry, robots_dir
from hashi_plan.robot.servos import load_servos


def test_profiles_carry_the_published_values_in_si():
    """paper = Table I; as_built = the authors' script (hardware-facts.md)."""
    paper, built = load_geometry("paper"), load_geometry("as_built")
    assert (paper.stick_length, paper.pitch_horn_length, paper.yaw_horn_length) == pytest.approx(
        (0.162, 0.028, 0.032)
    )
    assert (built.stick_length, built.yaw_horn_length) == pytest.approx((0.168, 0.036))
    assert paper.linkage_length == pytest.approx(0.0325) == paper.servo_offset
    assert paper.servo_angle_limit == pytest.approx(np.radians(20.0))
    assert load_geometry().profile == "paper"
    assert set(available_profiles()) == {"paper", "as_built"}


def test_every_quantity_states_unit_and_source():
    doc = tomllib.loads((robots_dir() / "hashi.toml").read_text())
    tables = [doc["common"], *doc["profiles"].values(), *doc["sticks"].values()]
    for table in tables:
        for key, entry in table.items():
            if key == "description":
                continue
            assert {"value", "unit", "source"} <= entry.keys(), key
            assert entry["source"].strip(), key
    for assumed in ("pivot_spacing", "ft_sensor_offset", "sock_radius"):
        assert doc["common"][assumed]["source"].startswith("assumption:")


def test_mounts_are_spaced_by_the_pivot_spacing():
    g = load_geometry()
    p0, p1 = (np.array(m.position) for m in g.mounts)
    assert np.linalg.norm(p1 - p0) == pytest.approx(g.pivot_spacing)
    assert p0[2] == p1[2] == pytest.approx(g.pivot_height)


def test_effective_servo_range_is_the_tighter_of_degrees_and_ticks():
    g = load_geometry()
    limits = joint_limits(g, load_servos(g), 0)
    # 1821..2275 ticks around 2048: 227 ticks = 19.951 deg, inside the nominal 20 deg.
    assert limits["pitch"] == pytest.approx((-227 * 2 * np.pi / 4096, 227 * 2 * np.pi / 4096))
    assert limits["platform"] == pytest.approx((0.0, 0.035))


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('default_profile = "paper"', 'default_profile = "nope"', "valid profiles"),
        ('value = 162.0, unit = "mm"', 'value = 162.0, unit = "furlong"', "valid units"),
        ('value = 162.0, unit = "mm"', 'value = -162.0, unit = "mm"', "must be positive"),
        ("pitch_servo_side = { value = 1,", "pitch_servo_side = { value = 0,", r"\+1 or -1"),
        ('schema = "hashi-robot/1"', 'schema = "hashi-robot/9"', "schema"),
    ],
)
def test_bad_robot_files_are_config_errors(tmp_path, old, new, message):
    text = (robots_dir() / "hashi.toml").read_text()
    assert old in text
    (tmp_path / "hashi.toml").write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=message):
        load_geometry(None, tmp_path / "hashi.toml")


def test_unknown_profile_lists_the_valid_ones():
    with pytest.raises(ConfigError, match=r"\['as_built', 'paper'\]"):
        load_geometry("prototype")
