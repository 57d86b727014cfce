"""Food items: shipped files, inertia against MuJoCo and Monte Carlo, surface geometry."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hashi_plan.errors import ConfigError, InputError
from hashi_plan.items import AXES, Item, available_items, items_dir, load_item, uniform_inertia

PAPER_TABLE = {  # name: grams, from the paper's grasping table (hardware-facts.md)
    "sushi_roll": 25,
    "frozen_scallop": 30,
    "raw_scallop": 38,
    "cooked_scallop": 25,
    "grape": 9,
    "potsticker": 29,
    "salmon_sashimi": 13,
    "tuna_nigiri": 50,
    "broccoli": 12,
    "shrimp_small": 7,
    "shrimp_medium": 14,
}


def test_every_table_row_and_hardness_block_ships():
    names = set(available_items())
    assert set(PAPER_TABLE) | {"edamame"} <= names
    assert len([n for n in names if n.startswith("silicone_")]) == 5
    for name, grams in PAPER_TABLE.items():
        assert load_item(name).mass == pytest.approx(grams * 1e-3)
    assert load_item("edamame").mass < 1e-3


def test_assumed_properties_say_so():
    for name in available_items():
        item = load_item(name)
        for key in ("friction", "contact_stiffness", "damage_force"):
            assert (
                item.sources[key].startswith("assumption: ")
                and len(item.sources[key]) > len("assumption: ") + 5
            )


def _mujoco_inertia(item: Item) -> np.ndarray:
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body()
    geom = body.add_geom()
    h = item.half_extents
    if item.shape in ("cylinder", "capsule"):
        k = AXES.index(item.axis)
        radius = h[(k + 1) % 3]
        half = h[k] - (radius if item.shape == "capsule" else 0.0)
        geom.size = [radius, half, 0.0]
        # the MuJoCo geom's axis is its z: turn it onto the item axis
        geom.quat = {
            "x": [0.5**0.5, 0, 0.5**0.5, 0],
            "y": [0.5**0.5, -(0.5**0.5), 0, 0],
            "z": [1, 0, 0, 0],
        }[item.axis]
        geom.type = {
            "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
            "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
        }[item.shape]
    else:
        geom.size = h if item.shape != "sphere" else [h[0], 0, 0]
        geom.type = {
            "box": mujoco.mjtGeom.mjGEOM_BOX,
            "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
        }[item.shape]
    geom.mass = item.mass
    model = spec.compile()
    return np.sort(model.body_inertia[1])


@pytest.mark.parametrize("name", sorted(available_items()))
def test_inertia_matches_mujoco(name):
    item = load_item(name)
    np.testing.assert_allclose(np.sort(item.inertia), _mujoco_inertia(item), rtol=1e-9)


@pytest.mark.parametrize("shape", ["box", "ellipsoid", "cylinder", "capsule"])
def test_inertia_matches_monte_carlo(shape):
    dims = {
        "box": (0.03, 0.02, 0.01),
        "ellipsoid": (0.03, 0.02, 0.01),
        "cylinder": (0.02, 0.02, 0.05),
        "capsule": (0.02, 0.02, 0.05),
    }[shape]
    item = dataclasses.replace(load_item("grape"), shape=shape, dimensions=dims, mass=1.0)
    rng = np.random.default_rng(0)
    h = item.half_extents
    points = rng.uniform(-h, h, size=(400_000, 3))
    inside = points[item.contains(points)]
    x, y, z = inside.T
    monte_carlo = [np.mean(y**2 + z**2), np.mean(x**2 + z**2), np.mean(x**2 + y**2)]
    np.testing.assert_allclose(uniform_inertia(shape, dims, 1.0, "z"), monte_carlo, rtol=0.02)


@pytest.mark.parametrize("name", sorted(available_items()))
def test_surface_points_are_on_the_surface_with_outward_normals(name):
    item = load_item(name)
    rng = np.random.default_rng(1)
    for direction in rng.normal(size=(50, 3)):
        point, normal = item.surface_point(direction)
        assert np.isclose(np.linalg.norm(normal), 1.0)
        assert np.cross(point, direction) @ np.cross(point, direction) < 1e-20  # on the ray
        assert item.contains(point * (1 - 1e-9)) and not item.contains(point * (1 + 1e-9))
        # The normal points outward: a step along it leaves the item, a step against it enters.
        assert not item.contains(point + 1e-6 * normal) and item.contains(point - 1e-6 * normal)


def test_bad_item_requests(tmp_path):
    with pytest.raises(ConfigError, match="valid items"):
        load_item("lobster")
    text = (items_dir() / "grape.toml").read_text()
    (tmp_path / "bad.toml").write_text(text.replace('shape = "ellipsoid"', 'shape = "torus"'))
    with pytest.raises(ConfigError, match="valid shapes"):
        load_item(tmp_path / "bad.toml")
    (tmp_path / "bad2.toml").write_text(text.replace("value = 9.0", "value = -9.0"))
    with pytest.raises(ConfigError, match="mass must be positive"):
        load_item(tmp_path / "bad2.toml")
    with pytest.raises(InputError):
        load_item("grape").surface_point([0.0, 0.0, 0.0])
