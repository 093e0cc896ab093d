"""A button lying behind a board is fitted to the edges the camera sees of it: its points the board
hides are not costed (costing them pulled it 5 mm onto the board's own outline), and a lying button
the network already reads as lying is moved onto its edges too (it kept the network's position)."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import Placement
from domains import pose as P
from domains.buttons.catalogue import BOARDS
from perception.posenet.resting import prior_poses
from perception.refine import EdgeAligner, behind_boxes, body_outline
from tests.views import error_mm, table_view

# the camera looks along the world -x axis: a part at smaller x than the board lies behind it
BEHIND = (
    Placement("board3", (0.42, 0.0), -np.pi / 2, "flat"),
    Placement("arrow_button", (0.37, 0.01), 0.3, "side"),
)
OPEN = (Placement("board3", (0.42, 0.0), -np.pi / 2, "flat"), Placement("red_button", (0.5, -0.05), 2.0, "side"))


def _guess(truth: np.ndarray) -> np.ndarray:
    """The network's pose of a part: 4-5 mm and 14 degrees of yaw off (a yaw about its own centre)."""
    out = truth.copy()
    out[:3, :3] = P.rot_z(0.25)[:3, :3] @ truth[:3, :3]
    out[:3, 3] += (0.004, -0.003, 0.0)
    return out


def _fit(view, name: str, occlude: bool) -> tuple[float, EdgeAligner]:
    image, K, T_cam_table, truth = view
    aligner = EdgeAligner(image, K, T_cam_table)
    if not occlude:
        aligner.occlude = lambda boards: None  # the search as it was: every point costed
    board = truth["board3"] @ P.make((0.002, 0.0, 0.0))
    _, out = prior_poses(
        ["board3", name], [0.9, 0.8], [board, _guess(truth[name])], np.linalg.inv(T_cam_table), aligner=aligner
    )
    return error_mm(out[1], truth[name], name), aligner


@pytest.fixture(scope="module")
def behind():
    return table_view(BEHIND)


def test_the_board_hides_the_points_behind_it_and_nothing_in_front(behind):
    image, K, T_cam_table, truth = behind
    camera = np.linalg.inv(T_cam_table)[:3, 3]
    box = [(truth["board3"], BOARDS["board3"].size)]
    pose = truth["arrow_button"]
    points = body_outline("arrow_button", pose, camera) @ pose[:3, :3].T + pose[:3, 3]
    hidden = behind_boxes(points, camera, box)
    assert 0.05 < hidden.mean() < 0.6  # part of the button, not all of it
    assert np.all(points[hidden, 2] < BOARDS["board3"].size[2])  # only what lies below the board's top
    # the same points moved to the camera's side of the board: none hidden
    towards = (camera - truth["board3"][:3, 3]) * [1.0, 1.0, 0.0]
    towards = 0.1 * towards / np.linalg.norm(towards)
    assert not behind_boxes(points + 2 * towards, camera, box).any()
    # the board's own top face: seen
    top = truth["board3"] @ np.array([[0.03, 0.01, BOARDS["board3"].size[2] / 2, 1.0]]).T
    assert not behind_boxes(top[:3].T, camera, box).any()


def test_a_button_lying_behind_a_board_is_fitted_past_it(behind):
    without, _ = _fit(behind, "arrow_button", occlude=False)
    assert without > 3.0  # the fault this mends
    error, aligner = _fit(behind, "arrow_button", occlude=True)
    assert error < 1.5, aligner.log


def test_a_button_the_network_reads_as_lying_is_moved_onto_its_edges():
    error, aligner = _fit(table_view(OPEN), "red_button", occlude=True)
    assert error < 1.5, aligner.log
