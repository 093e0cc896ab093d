"""The semantics sweep: double-check assignment over thresholds, the board's reversed twin, PR/F1."""

from __future__ import annotations

import numpy as np

from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS
from perception.plugin import Detection
from perception.semantics import SemanticImage, assign, count, pair_distances, plot, sweep

EMPTY = {s: None for b in BOARDS.values() for s in b.slot_names}


def scene(lift: float = 0.0, board_yaw: float = 0.0) -> list[Detection]:
    board = P.make((0.45, 0.0, BOARDS["board3"].size[2] / 2), P.rot_z(board_yaw))
    slots = BOARDS["board3"].slot_poses(board)
    red = BUTTONS["red_button"].seated_pose(slots["board3_slot1"])
    safety = BUTTONS["safety_button"].seated_pose(slots["board3_slot3"]) @ P.make((0, 0, lift))
    return [
        Detection("board3", board, 1.0, "board3"),
        Detection("board2", P.make((0.45, 0.2, 0.01)), 1.0, "board2"),
        Detection("red_button", red, 1.0, "red_button"),
        Detection("safety_button", safety, 1.0, "safety_button"),
        Detection("arrow_button", P.make((0.3, -0.2, 0.011)), 1.0, "arrow_button"),  # on the table
    ]


def test_double_check_assignment_and_thresholds():
    dist = pair_distances(scene(lift=0.012), "cc")
    assert assign(dist, 0.005) == {"board3_slot1": "red_button"}  # the jammed one is 12 mm up
    assert assign(dist, 0.020) == {"board3_slot1": "red_button", "board3_slot3": "safety_button"}
    assert "arrow_button" not in assign(dist, 0.080).values()  # far from every slot


def test_a_board_read_end_for_end_still_agrees():
    truth = {**EMPTY, "board3_slot1": "red_button", "board3_slot3": "safety_button"}
    dets = scene()
    dets[0] = Detection("board3", dets[0].pose @ P.make(rotation=P.rot_z(np.pi)), 1.0, "board3")  # seen end for end
    # the world-frame slot rule names the slots the same whichever end the pose shows
    assert assign(pair_distances(dets, "ads"), 0.01) == {"board3_slot1": "red_button", "board3_slot3": "safety_button"}
    # a reading with a board's slots reversed (another naming rule) still counts, as the thesis scores it
    assert count({"board3_slot3": "red_button", "board3_slot1": "safety_button"}, truth) == (2, 0, 0)
    assert count({"board3_slot2": "red_button"}, truth) == (0, 1, 2)


def test_sweep_finds_the_threshold_that_separates_seated_from_jammed(tmp_path):
    truth = {**EMPTY, "board3_slot1": "red_button"}  # the safety button is jammed: not in
    images = [SemanticImage(scene(lift=0.012), truth) for _ in range(3)]
    result = sweep(images, thresholds=np.array([0.002, 0.006, 0.010, 0.030]))
    for metric in ("cc", "ads"):
        r = result[metric]
        assert r["best"]["f1"] == 1.0 and r["best"]["threshold_mm"] < 12
        assert r["precision"][-1] == 0.5 and r["recall"][-1] == 1.0  # at 30 mm the jammed one counts too
    plot(result, tmp_path / "pr.png")
    assert (tmp_path / "pr.png").stat().st_size > 5000
    assert result["ads_cc_time_ratio"] > 0
