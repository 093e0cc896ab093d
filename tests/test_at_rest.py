"""The executor takes a part at the rest the state gives it: a board flat, a button the state puts on the
table or in a slot upright, whatever tilt the reading carries; a lying button as read. Checked on the
poses it re-targets moves onto, and on an insertion where every reading is tilted."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.cell import Cell
from app.executor import CellExecutor
from app.scene import random_scene
from domains import pose as P
from perception.oracle import OraclePerception
from perception.scene import SceneManager

TILT = np.radians(6.0)


class TiltedOracle(OraclePerception):
    """Simulator poses, every one turned TILT about the world's x axis at its own origin: a reading
    whose position is right and whose tilt is wrong."""

    def perceive(self, observation, truth=None):
        out = []
        for d in super().perceive(observation, truth):
            pose = d.pose.copy()
            pose[:3, :3] = P.rot_x(TILT) @ pose[:3, :3]
            out.append(replace(d, pose=pose))
        return out


def test_a_tilted_reading_of_a_standing_part_is_taken_upright_and_a_lying_one_as_read():
    # seed 3: the red button lies on its side, the arrow stands on the table, the safety button is seated
    with Cell(random_scene(3, allow_side=True, slot_probability=0.3)) as cell:
        executor = CellExecutor(cell, TiltedOracle(), SceneManager(cell.scene.object_names))
        state = {str(a) for a in executor.perceive()}
        assert "is_on_table(arrow_button)" in state and "is_button_in_slot(safety_button, board2_slot1)" in state
        read = {d.name: d.pose for d in executor.detections}
        for name in ("arrow_button", "safety_button", "board2", "board3"):
            pose = executor.perceived_pose(name)
            assert np.allclose(pose[:3, 2], (0, 0, 1), atol=1e-9), name  # upright, or flat
            assert np.allclose(pose[:3, 3], read[name][:3, 3])  # where it was read
            assert P.yaw(pose) == pytest.approx(P.yaw(read[name]))  # heading as read
        assert np.allclose(executor.perceived_pose("red_button"), read["red_button"])  # lying: as read
        slot = executor.perceived_pose("board3_slot1")  # a slot from the flat board: on the table's normal
        assert np.allclose(slot[:3, 2], (0, 0, 1), atol=1e-9)


@pytest.mark.parametrize("at_rest", [True, False])
def test_an_insertion_aimed_along_tilted_readings_goes_in_without_a_jam_once_they_are_taken_upright(
    monkeypatch, at_rest
):
    """Aimed along readings 6 degrees off, the grasp takes the upright button tilted in the hand and the
    insertion tilts the stem towards the slot's tilted axis, 0.5 mm of clearance over 14 mm of stem:
    it jams on the rim (bench/solve insert_one seed 2). Taken upright, it goes straight in. Without
    the rests the test sees the jam, which is what says it can fail."""
    from app.solve import parse_goals, solve
    from bench.solve import make_task
    from domains import library

    if not at_rest:
        monkeypatch.setattr(CellExecutor, "_at_rest", lambda self, name, pose: pose)
    scene, goals = make_task("insert_one", 2)
    with Cell(scene) as cell:
        report = solve(cell, library.load(), parse_goals(goals, scene.object_names), TiltedOracle())
        jams = [e for e in report.events if e["event"] == "jammed"]
        assert report.success
        assert bool(jams) != at_rest, jams
