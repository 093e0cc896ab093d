"""Scenes are deterministic by seed, and bad scene files fail with one line naming the problem."""

from __future__ import annotations

import numpy as np
import pytest

from app.cell import Cell
from app.scene import SceneError, load_scene, parse_scene, random_scene


def test_same_seed_same_scene_and_image():
    a, b = Cell(random_scene(11)), Cell(random_scene(11))
    try:
        for name in a.bodies:
            assert np.allclose(a.pose(name), b.pose(name), atol=1e-9)
        assert np.array_equal(a.render().rgb, b.render().rgb)
    finally:
        a.close()
        b.close()


def test_different_seeds_differ():
    assert random_scene(1).placements != random_scene(2).placements


def test_random_scenes_keep_board_yaw_and_do_not_overlap():
    for seed in range(30):
        scene = random_scene(seed)
        for p in scene.placements:
            if p.name.startswith("board"):
                assert abs(p.yaw) <= np.radians(60)
        table = [np.array(p.xy) for p in scene.placements if p.slot is None]
        d = [np.linalg.norm(x - y) for i, x in enumerate(table) for y in table[i + 1 :]]
        assert min(d) > 0.04


def test_scene_roundtrips_through_yaml(tmp_path):
    scene = random_scene(5)
    path = tmp_path / "scene.yaml"
    path.write_text(scene.to_yaml())
    again = load_scene(path)
    assert again.object_names == scene.object_names
    for p, q in zip(again.placements, scene.placements, strict=True):
        assert p.slot == q.slot and p.resting == q.resting
        assert np.allclose(p.xy, q.xy, atol=1e-6)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("objects: [1, 2", "not valid YAML at line"),
        ("- a\n- b\n", "expected a mapping"),
        ("objects:\n  purple_button: {xy: [0.4, 0]}\n", "unknown object; catalogue: board2"),
        ("objects:\n  board2: {xy: [0.4]}\n", "board2.xy: expected a list of 2 numbers"),
        ("objects:\n  board2: {xy: [0.4, 0]}\n  red_button: {slot: board2_slot7}\n", "unknown slot 'board2_slot7'"),
        ("objects:\n  red_button: {slot: board3_slot1}\n", "board3, which is not in the scene"),
        ("objects:\n  red_button: {xy: [0.4, 0], resting: flying}\n", "valid: upright, side"),
        ("objects:\n  board3: {xy: [0.4, 0], yaw: 2.0}\n", "beyond +-60 deg"),
        ("marker: {id: 99}\nobjects: {}\n", "valid: 0..49"),
        ("colour: red\nobjects: {}\n", "unknown key 'colour'"),
        ("version: 7\nobjects: {}\n", "unsupported scene version 7"),
    ],
)
def test_malformed_scene_gives_one_clear_line(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SceneError, match=message.replace("+", r"\+").replace("(", r"\(")) as info:
        load_scene(path)
    assert "\n" not in str(info.value)


def test_missing_scene_file():
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene("/nonexistent/scene.yaml")


def test_parse_scene_accepts_a_minimal_scene():
    scene = parse_scene({"objects": {"board2": {"xy": [0.45, 0.0]}, "red_button": {"slot": "board2_slot1"}}})
    assert scene.placement("red_button").slot == "board2_slot1"
