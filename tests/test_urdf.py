"""The generated URDF: up to date, parsed by standard parsers, loops declared in the file."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import hashi_plan
from hashi_plan.errors import ConfigError
from hashi_plan.robot.geometry import available_profiles, load_geometry, robots_dir
from hashi_plan.robot.loops import LOOP_NS, read_loop_closures
from hashi_plan.robot.servos import load_servos
from hashi_plan.robot.urdf import build_urdf, urdf_path

FRAMES = (
    "tip",
    "ft_sensor",
    "pitch_horn_end",
    "yaw_horn_end",
    "pitch_linkage_end",
    "yaw_linkage_end",
    "pitch_backend",
    "yaw_backend",
)


@pytest.mark.parametrize("profile", available_profiles())
def test_checked_in_urdf_matches_the_generator(profile):
    geometry = load_geometry(profile)
    generated = build_urdf(geometry, load_servos(geometry))
    assert urdf_path(profile).read_text(encoding="utf-8") == generated, (
        f"{urdf_path(profile)} is stale: run `hashi-plan robot build`"
    )


def test_urdf_changes_when_the_geometry_changes(tmp_path):
    """The generator reads the TOML: editing a length changes the URDF."""
    text = (robots_dir() / "hashi.toml").read_text()
    (tmp_path / "hashi.toml").write_text(text.replace("value = 162.0", "value = 150.0"))
    edited = load_geometry("paper", tmp_path / "hashi.toml")
    assert edited.stick_length == pytest.approx(0.150)
    base = load_geometry("paper")
    assert build_urdf(edited, load_servos(edited)) != build_urdf(base, load_servos(base))


def test_every_moving_link_has_positive_mass_and_inertia(paper_robot):
    model = paper_robot.pin_model
    for joint_id in range(1, model.njoints):
        inertia = model.inertias[joint_id]
        assert inertia.mass > 0.0, model.names[joint_id]
        assert np.all(np.linalg.eigvalsh(inertia.inertia) > 0.0), model.names[joint_id]


def test_named_frames_exist_in_both_models_and_match_the_closed_form_at_home(paper_robot):
    robot = paper_robot
    model, data = robot.pin_model, robot.pin_model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    mj_data = mujoco.MjData(robot.mj_model)
    mujoco.mj_kinematics(robot.mj_model, mj_data)
    points = {k: robot.sticks[k].points(np.zeros(3)) for k in (0, 1)}
    g = robot.geometry
    expected_on_axis = {"ft_sensor": -g.ft_sensor_offset, "tip": g.stick_length}
    for stick in (0, 1):
        for frame in FRAMES:
            name = f"s{stick}_{frame}"
            pin_pos = data.oMf[model.getFrameId(name, pin.BODY)].translation
            np.testing.assert_allclose(mj_data.body(name).xpos, pin_pos, atol=1e-12)
            key = {"pitch_linkage_end": "pitch_backend", "yaw_linkage_end": "yaw_backend"}.get(
                frame, frame
            )
            if key in points[stick]:
                expected = robot.tip_in_gripper(stick, points[stick][key])
            else:
                expected = robot.tip_in_gripper(stick, [0.0, 0.0, expected_on_axis[frame]])
            np.testing.assert_allclose(pin_pos, expected, atol=1e-12)


def test_standard_parsers_ignore_the_loop_elements_and_xml_sees_them():
    root = ET.parse(urdf_path("paper")).getroot()
    closures = root.findall(f"{{{LOOP_NS}}}loop_closure")
    assert len(closures) == 4
    assert {c.get("type") for c in closures} == {"point"}
    # urdfdom (through Pinocchio) and MuJoCo both load the file with the elements present.
    assert pin.buildModelFromUrdf(str(urdf_path("paper"))).nq == 22
    assert mujoco.MjSpec.from_file(str(urdf_path("paper"))).compile().nq == 22


def test_loops_come_from_the_file_not_the_code(tmp_path):
    """Drop one closure from a copy of the robot folder: the loaded models have three loops."""
    for name in ("hashi.toml", "servos.toml", "hashi.urdf"):
        shutil.copy(robots_dir() / name, tmp_path / name)
    tree = ET.parse(tmp_path / "hashi.urdf")
    root = tree.getroot()
    root.remove(root.findall(f"{{{LOOP_NS}}}loop_closure")[-1])
    tree.write(tmp_path / "hashi.urdf")
    robot = hashi_plan.load_robot("paper", robot_dir=tmp_path)
    assert len(robot.loops) == 3
    assert len(robot.pin_constraints) == 3
    assert robot.mj_model.neq == 3


def test_a_loop_naming_a_missing_frame_is_a_config_error(tmp_path):
    text = urdf_path("paper").read_text()
    bad = text.replace('<hashi:frame link="s0_pitch_backend" />', '<hashi:frame link="nowhere" />')
    assert bad != text
    (tmp_path / "bad.urdf").write_text(bad)
    with pytest.raises(ConfigError, match="nowhere"):
        read_loop_closures(tmp_path / "bad.urdf")
