"""One contract over every registered perception plugin, plus the oracle's own options."""

from __future__ import annotations

import numpy as np
import pytest

from app.cell import Cell
from app.executor import CellExecutor
from app.scene import random_scene
from domains.buttons.catalogue import CATALOGUE
from perception.plugin import PerceptionError, available, load
from perception.scene import SceneManager


@pytest.fixture(scope="module")
def cell():
    c = Cell(random_scene(21, allow_side=False))
    yield c
    c.close()


def test_oracle_is_registered():
    assert "oracle" in available()


@pytest.mark.parametrize("name", sorted(available()))
def test_plugin_contract(name, cell):
    plugin = load(name)
    assert plugin.name == name and plugin.description
    executor = CellExecutor(cell, plugin, SceneManager(cell.scene.object_names))
    state = executor.perceive()
    labels = {d.label for d in executor.detections}
    assert labels <= set(CATALOGUE) | {"unknown_button"}
    for d in executor.detections:
        assert d.pose.shape == (4, 4) and np.allclose(d.pose[:3, :3] @ d.pose[:3, :3].T, np.eye(3), atol=1e-6)
        assert 0.0 <= d.score <= 1.0
    assert any(a.predicate == "is_gripper_empty" for a in state)


def test_unknown_plugin_lists_the_available_ones():
    with pytest.raises(PerceptionError, match="unknown perception plugin 'lidar'; available: .*oracle"):
        load("lidar")


def test_oracle_noise_is_seeded_and_sized(cell):
    obs = CellExecutor(cell, load("oracle"), SceneManager(cell.scene.object_names)).observation(False)
    a = load("oracle", noise_mm=2.0, noise_deg=2.0, seed=4).perceive(obs, cell)
    b = load("oracle", noise_mm=2.0, noise_deg=2.0, seed=4).perceive(obs, cell)
    assert all(np.array_equal(x.pose, y.pose) for x, y in zip(a, b, strict=True))
    many = [load("oracle", noise_mm=2.0, seed=s).perceive(obs, cell) for s in range(60)]
    errors = np.array([d.pose[:3, 3] - cell.pose(d.name)[:3, 3] for run in many for d in run])
    assert 1.6e-3 < errors.std() < 2.4e-3  # sigma 2 mm per axis


def test_oracle_dropout_drops_detections(cell):
    obs = CellExecutor(cell, load("oracle"), SceneManager(cell.scene.object_names)).observation(False)
    counts = [len(load("oracle", dropout=0.5, seed=s).perceive(obs, cell)) for s in range(40)]
    assert 0.3 * 5 < np.mean(counts) < 0.7 * 5
