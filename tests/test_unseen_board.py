"""A button standing in a board the network missed is placed at the slot's height, not 6 mm lower on
the table, when its head fits the image better there (in a near view); one on the table stays there."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import CameraSpec, Placement
from domains import pose as P
from domains.buttons.catalogue import BOARDS
from perception.posenet.resting import RECALL_FLOOR, prior_poses
from perception.refine import EdgeAligner
from tests.views import error_mm, table_view

INVENTORY = ("board2", "board3", "red_button", "arrow_button", "safety_button")
PLACED = (
    Placement("board2", (0.46, -0.12), -np.pi / 2 + 0.1, "flat"),
    Placement("red_button", slot="board2_slot1"),
    Placement("arrow_button", (0.40, 0.08), 0.4, "upright"),
)


# a near view, as the near AR set's backgrounds (about 28 cm): from the cell's camera, 60 cm off, the
# two heights' head outlines differ by a hundredth of a pixel less than the margin asks
NEAR = CameraSpec(eye=(0.62, -0.03, 0.2), target=(0.43, -0.03, 0.0))


@pytest.fixture(scope="module")
def scene():
    return table_view(PLACED, NEAR)


def _placed(scene, name: str, inventory) -> tuple[float, EdgeAligner]:
    """Only the button detected (its board not), 1 mm off, the height the network reads wrong."""
    image, K, T_cam_table, truth = scene
    seen = P.make((0.001, -0.001, -0.004)) @ truth[name]
    aligner = EdgeAligner(image, K, T_cam_table)
    _, out = prior_poses([name], [0.9], [seen], np.linalg.inv(T_cam_table), aligner=aligner, inventory=inventory)
    return error_mm(out[0], truth[name], name), aligner


def test_a_button_in_a_board_the_network_missed_is_placed_at_the_slot_height(scene):
    without, _ = _placed(scene, "red_button", inventory=None)  # no inventory: no board may be unseen
    assert without > 4.0  # the fault this mends: on the table, 6 mm low
    error, aligner = _placed(scene, "red_button", INVENTORY)
    assert error < 1.5, aligner.log


def test_a_button_on_the_table_stays_on_it(scene):
    error, aligner = _placed(scene, "arrow_button", INVENTORY)
    assert error < 1.5, aligner.log


def test_the_slot_height_is_the_unseen_boards_own(scene, monkeypatch):
    """Where the only board the inventory misses is taller (a catalogue whose boards differ), its slots
    hold a button 10 mm higher than the board it stands in: that height fits no better than the table."""
    from dataclasses import replace

    from perception.posenet import resting

    board3 = resting.BOARDS["board3"]
    monkeypatch.setitem(resting.BOARDS, "board3", replace(board3, size=(*board3.size[:2], board3.size[2] + 0.01)))
    only_the_tall_one = ("board3", "red_button", "arrow_button", "safety_button")
    error, aligner = _placed(scene, "red_button", only_the_tall_one)
    assert error > 4.0, aligner.log
    error, aligner = _placed(scene, "red_button", INVENTORY)  # board2's own height among them
    assert error < 1.5, aligner.log


@pytest.mark.parametrize("score, seated", [(0.05, False), (0.2, True)])
def test_a_board_read_below_the_recall_floor_seats_no_button(scene, score, seated):
    """The evaluation ranks readings down to 0.05, the plugin's network stops at the recall floor: a
    board read under it seats nothing, as the plugin never sees it. A phantom board2 with a slot under
    the standing arrow button seats it 6 mm too high at 0.2, and leaves it on the table at 0.05."""
    assert 0.05 < RECALL_FLOOR <= 0.2  # the two readings straddle the floor
    image, K, T_cam_table, truth = scene
    arrow = truth["arrow_button"]
    slot = BOARDS["board2"].slot_offsets()["board2_slot1"]
    under = P.make((arrow[0, 3], arrow[1, 3], 0.0)) @ np.linalg.inv(P.make((slot[0, 3], slot[1, 3], 0.0)))
    phantom = under @ P.make((0.0, 0.0, BOARDS["board2"].size[2] / 2))
    seen = P.make((0.001, -0.001, 0.0)) @ arrow
    # no edge alignment: the phantom's own fit would slide it off the arrow (it has no edges there)
    _, out = prior_poses(["board2", "arrow_button"], [score, 0.9], [phantom, seen], np.linalg.inv(T_cam_table))
    height_mm = (out[1][2, 3] - arrow[2, 3]) * 1000
    assert (height_mm > 4.0) == seated, height_mm
    if not seated:
        assert error_mm(out[1], arrow, "arrow_button") < 2.0
