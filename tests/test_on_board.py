"""A button standing on a board's top beside a hole (an insertion that missed it) is seen standing
there, not seated in the hole its ray passes near: the slot rule alone reported such a miss as an
insertion done, and the tree went on as if it were (the loop, `three` seed 15)."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from app.scene import Placement
from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS
from perception.posenet import resting
from perception.posenet.resting import prior_poses
from perception.refine import EdgeAligner
from tests.views import error_mm, table_view

PLACED = (
    Placement("board3", (0.46, -0.12), -np.pi / 2 + 0.1, "flat"),
    Placement("arrow_button", (0.35, 0.1), 0.0, "upright"),
)


def _on_top(cell) -> None:
    """The arrow moved onto board3's top, 12 mm along the board from slot 3's hole."""
    board = cell.pose("board3")
    top = BOARDS["board3"].slot_offsets()["board3_slot3"][:3, 3] + [-0.012, 0.0, 0.0]
    standing = board @ P.make((*top[:2], BOARDS["board3"].size[2] / 2 + BUTTONS["arrow_button"].height / 2))
    pos, quat = P.to_xyz_quat(standing)
    pb.resetBasePositionAndOrientation(cell.bodies["arrow_button"], pos, quat, physicsClientId=cell.client)


@pytest.fixture(scope="module")
def scene():
    return table_view(PLACED, arrange=_on_top)


def _placed(scene):
    image, K, T_cam_table, truth = scene
    seen = P.make((0.001, -0.001, 0.0)) @ truth["arrow_button"]
    aligner = EdgeAligner(image, K, T_cam_table)
    _, out = prior_poses(
        ["board3", "arrow_button"], [0.9, 0.8], [truth["board3"], seen], np.linalg.inv(T_cam_table), aligner=aligner
    )
    return error_mm(out[1], truth["arrow_button"], "arrow_button"), aligner


def test_a_button_standing_on_a_board_beside_its_hole_is_seen_there(scene):
    error, aligner = _placed(scene)
    assert error < 1.5, aligner.log


def test_without_the_hypothesis_it_is_seated_in_the_hole(scene, monkeypatch):
    monkeypatch.setattr(resting, "ON_BOARD_FIT_PX", -1.0)  # no fit is good enough: the slot rule alone
    error, aligner = _placed(scene)
    assert error > 10.0, aligner.log
