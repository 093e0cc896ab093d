"""Two detections of one board name apart: the better-scored is the one the buttons are seated on and
the naming takes, so it holds the pose that fits the board's edges best. A spurious detection 80 mm
off the board, scored above the true one, kept the button in the board from being seated."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import Placement
from domains import pose as P
from perception.posenet import resting
from perception.posenet.resting import prior_poses
from perception.refine import EdgeAligner
from tests.views import error_mm, table_view

PLACED = (
    Placement("board3", (0.46, -0.12), -np.pi / 2 + 0.1, "flat"),
    Placement("red_button", slot="board3_slot2"),
)


@pytest.fixture(scope="module")
def scene():
    return table_view(PLACED)


def _prior(scene):
    image, K, T_cam_table, truth = scene
    board = truth["board3"]
    # across its width, on the bare table (from 80 mm off, the retried fit finds the board by itself)
    stray = board @ P.make((0.0, 0.12, 0.0))
    near = board @ P.make((0.002, 0.001, 0.0))
    red = P.make((0.001, -0.001, 0.0)) @ truth["red_button"]
    aligner = EdgeAligner(image, K, T_cam_table)
    labels, out = prior_poses(
        ["board3", "board3", "red_button"],
        [0.8, 0.45, 0.9],
        [stray, near, red],
        np.linalg.inv(T_cam_table),
        aligner=aligner,
    )
    return labels, out, truth, aligner


def test_the_better_scored_board_of_a_name_holds_the_best_fitting_pose(scene):
    labels, out, truth, aligner = _prior(scene)
    assert labels[:2] == ["board3", "board3"]
    assert error_mm(out[0], truth["board3"], "board3") < 1.5, aligner.log
    assert error_mm(out[2], truth["red_button"], "red_button") < 2.0, aligner.log


def test_without_it_the_button_is_not_seated(scene, monkeypatch):
    monkeypatch.setattr(resting, "_best_fitting", lambda *args: None)
    _, out, truth, aligner = _prior(scene)
    assert error_mm(out[0], truth["board3"], "board3") > 20.0, aligner.log
    assert error_mm(out[2], truth["red_button"], "red_button") > 4.0, aligner.log
