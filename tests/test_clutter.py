"""Clutter: objects on the table the task was not told about. They are real bodies (seen, collided
with, judged) but no inventory entry, so perception is never handed their names and no goal can use
them; a seed's parts are the same with or without them."""

from __future__ import annotations

import numpy as np
import pytest

from app.cell import Cell
from app.executor import observe
from app.scene import SceneError, load_scene, parse_scene, random_scene
from app.solve import parse_goals, solve
from domains import library
from domains.atoms import VocabularyError
from perception.oracle import OraclePerception


def test_clutter_leaves_the_seeds_parts_alone_and_round_trips(puck, tmp_path):
    plain, cluttered = random_scene(4, allow_side=False), random_scene(4, allow_side=False, clutter=(puck,))
    assert cluttered.placements == plain.placements
    assert [c.name for c in cluttered.clutter] == [puck] and puck not in cluttered.object_names
    xy = np.array(cluttered.clutter[0].xy)
    for p in cluttered.placements:
        if p.slot is None:
            assert np.linalg.norm(xy - np.array(p.xy)) > 0.05  # placed clear of every part on the table
    path = tmp_path / "scene.yaml"
    path.write_text(cluttered.to_yaml())
    again = load_scene(path)
    assert again.clutter[0].name == puck
    assert np.allclose(again.clutter[0].xy, cluttered.clutter[0].xy, atol=1e-6)


@pytest.mark.parametrize(
    ("clutter", "message"),
    [
        ({"mug_green": {"xy": [0.4, 0.0]}}, "'mug_green' is not a user object"),
        ({"puck_yellow": {"xy": [0.4]}}, "clutter.puck_yellow.xy: expected a list of 2 numbers"),
        ({"puck_yellow": {"xy": [0.4, 0.0], "resting": "side"}}, "'side' is not a resting pose of puck_yellow"),
    ],
)
def test_bad_clutter_is_one_line(puck, clutter, message):
    with pytest.raises(SceneError, match=message) as err:
        parse_scene({"objects": {"board3": {"xy": [0.44, 0.13]}}, "clutter": clutter})
    assert "\n" not in str(err.value)


def test_the_cell_sees_clutter_the_robot_does_not_know_and_the_task_still_runs(puck):
    spec = parse_scene(
        {
            "seed": 7,
            "objects": {
                "board2": {"xy": [0.46, -0.16], "yaw": 0.2},
                "board3": {"xy": [0.44, 0.13], "yaw": -0.35},
                "red_button": {"xy": [0.36, -0.01], "yaw": 0.4},
            },
            "clutter": {puck: {"xy": [0.34, 0.22]}},
        }
    )
    with pytest.raises(VocabularyError, match="puck_yellow"):
        parse_goals([f"is_button_in_slot({puck}, board3_slot1)"], spec.object_names)
    with Cell(spec) as cell:
        start = cell.pose(puck)[:3, 3].copy()
        assert abs(start[2] - 0.007) < 1.5e-3  # resting on its flat face
        assert puck not in observe(cell).inventory
        seen = cell.render(segmentation=True).segmentation == cell.bodies[puck]
        assert seen.sum() > 200  # in the camera's image, a yellow disc a robot could mistake
        goals = parse_goals(["is_button_in_slot(red_button, board3_slot2)"], spec.object_names)
        report = solve(cell, library.load(), goals, OraclePerception())
        moved = np.linalg.norm(cell.pose(puck)[:3, 3] - start)
        # nothing perceived it, so the robot's world model never held it: it was not planned around
        assert puck not in cell.model.checker.bodies and "red_button" in cell.model.checker.bodies
    assert report.success, report.status
    assert moved < 0.002  # the arm worked around it


class _PuckReadAsSafety(OraclePerception):
    """A detector that takes the puck for the safety button wherever the puck is, as the trained nets do
    (bench/decoys.py: about once an image), and sees the real safety button not at all."""

    def __init__(self, puck: str, lift: float):
        super().__init__()
        self.puck, self.lift = puck, lift

    def perceive(self, observation, truth=None):
        out = []
        for d in super().perceive(observation, truth):
            if d.name == "safety_button":
                pose = d.pose.copy()
                pose[:3, 3] = truth.pose(self.puck)[:3, 3] + (0.0, 0.0, self.lift)
                d = type(d)(d.label, pose, d.score, d.name)
            out.append(d)
        return out


def test_a_look_alike_read_as_the_part_is_what_the_fingers_close_on_and_the_truth_says_so(puck):
    """The motion checker knows the simulator's bodies; it must not use that to keep the fingers off a
    look-alike the perception named as the part (a real cell's checker could not): the arm goes down on
    the puck as if it were the safety button, the taught grasp at the head's height closes over the
    lower puck and misses, and the task is judged failed from truth."""
    spec = parse_scene(
        {
            "seed": 7,
            "objects": {
                "board2": {"xy": [0.46, -0.16], "yaw": 0.2},
                "board3": {"xy": [0.44, 0.13], "yaw": -0.35},
                "safety_button": {"xy": [0.36, -0.01]},
            },
            "clutter": {puck: {"xy": [0.34, 0.22]}},
        }
    )
    with Cell(spec) as cell:
        puck_start = cell.pose(puck)[:3, 3].copy()
        safety_start = cell.pose("safety_button")[:3, 3].copy()
        lift = safety_start[2] - puck_start[2]
        goals = parse_goals(["is_button_in_slot(safety_button, board3_slot3)"], spec.object_names)
        report = solve(cell, library.load(), goals, _PuckReadAsSafety(puck, lift))
        safety_moved = np.linalg.norm(cell.pose("safety_button")[:3, 3] - safety_start)
    assert not any(puck in e.get("why", "") for e in report.events if e["event"] == "refused"), report.events
    misses = [e for e in report.events if e["event"] == "grasp miss"]
    assert misses and all(e["expected"] == "safety_button" for e in misses)
    assert safety_moved < 0.002
    assert not report.success and "is_button_in_slot(safety_button, board3_slot3)" not in report.truth_state
