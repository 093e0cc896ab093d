"""Environments: environment 0 is the cell exactly as built, others are other rooms (a printed table top,
other light) that a scene file can carry, and a capture shared out over them keeps the marker usable."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.cell import Cell
from app.environments import capture_in, environment, parse_environments
from app.scene import LookSpec, SceneError, SceneSpec, load_scene, random_scene
from perception.backgrounds import capture


def _table_pixels(rgb: np.ndarray) -> np.ndarray:
    return rgb[500:700, 300:500].reshape(-1, 3).astype(float)  # bare table in front of the parts


def test_environment_zero_is_the_cell_as_built_and_others_are_other_rooms():
    assert environment(0) == LookSpec() and environment(4) == environment(4) != environment(5)
    scene = random_scene(5003)
    with Cell(scene) as cell:
        built = cell.render().rgb
        settled = {n: cell.pose(n) for n in scene.object_names}
    with Cell(replace(scene, look=environment(0))) as cell:
        assert np.array_equal(cell.render().rgb, built)
    plain = _table_pixels(built)
    for k in (1, 4):
        with Cell(replace(scene, look=environment(k))) as cell:
            other = _table_pixels(cell.render().rgb)
            for n, pose in settled.items():  # a look changes how the cell looks, not what happens in it
                assert np.allclose(cell.pose(n), pose, atol=1e-9), n
        # another colour, and a grain the plain top does not have
        assert np.abs(other.mean(0) - plain.mean(0)).max() > 15
        assert other.std(0).mean() > plain.std(0).mean() + 4


def test_a_scene_file_carries_its_look(tmp_path):
    scene = replace(random_scene(2), look=environment(3))
    path = tmp_path / "scene.yaml"
    path.write_text(scene.to_yaml())
    again = load_scene(path)
    assert again.look.texture_seed == 3 and np.allclose(again.look.table_rgb, scene.look.table_rgb, atol=1e-6)
    assert "look" not in random_scene(2).to_dict()  # the cell as built writes no look


def test_environment_lists_and_a_bad_one():
    assert parse_environments("0") == [0]
    assert parse_environments("0-3") == [0, 1, 2, 3]
    assert parse_environments("1-3,7,2") == [1, 2, 3, 7]
    with pytest.raises(SceneError, match=r"--environments '3-1': give numbers and ranges"):
        parse_environments("3-1")


def test_a_capture_shared_over_rooms_finds_the_marker_in_each():
    with Cell(SceneSpec(seed=5, placements=())) as cell:
        plain, _ = capture(cell, 2, "cell", seed=5)
    same, _ = capture_in([0], 2, "cell", 5)
    assert all(np.array_equal(a.image, b.image) for a, b in zip(plain, same, strict=True))
    shared, skipped = capture_in([0, 11], 3, "cell", 5)
    assert len(shared) == 3 and not skipped
    assert np.array_equal(shared[0].image, plain[0].image) and np.array_equal(shared[1].image, plain[1].image)
    room = shared[2]
    assert np.abs(_table_pixels(room.image).mean(0) - _table_pixels(plain[0].image).mean(0)).max() > 15
    assert room.table_truth is not None
    err = [np.linalg.norm(b.table[:3, 3] - b.table_truth[:3, 3]) * 1000 for b in (*plain, room)]
    # the one marker gives the table on a printed top as well as on the plain one (about 5 mm at the
    # cell camera's 66 cm; four markers take it to 0.1 mm, tests/test_markers.py)
    assert err[2] < 1.5 * max(err[:2]) + 1.0, err
