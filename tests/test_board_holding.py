"""A board the image shows only part of is pinned by the buttons standing in its slots: alone, its
edges hold it 17-34 mm along its length from where it is; moved with its buttons as one body, it and
the buttons come back within a millimetre or two."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import Placement
from domains import pose as P
from perception import refine
from perception.posenet.resting import prior_poses
from perception.refine import EdgeAligner
from tests.views import error_mm, table_view

# the board3 runs across the image (the camera looks along the world x axis), so columns cut it
PLACED = (
    Placement("board3", (0.46, -0.12), -np.pi / 2 + 0.1, "flat"),
    Placement("safety_button", slot="board3_slot2"),
    Placement("red_button", slot="board3_slot3"),
)
BUTTONS = ("safety_button", "red_button")


@pytest.fixture(scope="module")
def scene():
    return table_view(PLACED)


def _columns(image, K, T_cam_table, board, lo: float, hi: float):
    """The image between the columns where the board's axis is at `lo` and `hi` (m along it)."""
    u = []
    for x in (lo, hi):
        p = (T_cam_table @ board @ np.array([x, 0.0, 0.0, 1.0]))[:3]
        u.append(K[0, 0] * p[0] / p[2] + K[0, 2])
    a, b = (int(v) for v in sorted(u))
    K2 = K.copy()
    K2[0, 2] -= a
    return np.ascontiguousarray(image[:, a:b]), K2


@pytest.mark.parametrize(
    "span, along",
    [
        ((-0.06, 0.06), 0.018),  # both ends beyond the image: the sides say nothing along the board
        ((-0.06, 0.06), -0.018),
    ],
)
def test_a_cut_board_is_moved_onto_the_buttons_standing_in_its_slots(scene, monkeypatch, span, along):
    image, K, T_cam_table, truth = scene
    # since session 40 a poor fit is searched again from a pitch along and turned across
    # (`_board_restarts`), which finds this board alone too: held off, the buttons' pull is what is tested
    monkeypatch.setattr(refine, "BOARD_RETRY_PX", np.inf)
    T_table_cam = np.linalg.inv(T_cam_table)
    cut, cut_K = _columns(image, K, T_cam_table, truth["board3"], *span)
    guess = truth["board3"] @ P.make((along, 0.0, 0.0), P.rot_z(np.radians(2)))
    _, alone = prior_poses(["board3"], [0.9], [guess], T_table_cam, aligner=EdgeAligner(cut, cut_K, T_cam_table))
    assert error_mm(alone[0], truth["board3"], "board3") > 15.0  # the fault this mends
    seen = [P.make((0.001, -0.001, 0.0)) @ truth[name] for name in BUTTONS]  # the network's, a mm off
    aligner = EdgeAligner(cut, cut_K, T_cam_table)
    _, held = prior_poses(["board3", *BUTTONS], [0.9, 0.9, 0.8], [guess, *seen], T_table_cam, aligner=aligner)
    assert error_mm(held[0], truth["board3"], "board3") < 1.5, aligner.log
    for name, pose in zip(BUTTONS, held[1:], strict=True):
        assert error_mm(pose, truth[name], name) < 2.0, (name, aligner.log)


def test_a_board_its_edges_place_is_not_pulled_by_a_button_seen_off_centre(scene):
    """A whole board, and a button the network puts 12 mm from its slot (a weak detection of a seated
    button's head): the board stays where its edges are, and the button is seated in its slot."""
    image, K, T_cam_table, truth = scene
    T_table_cam = np.linalg.inv(T_cam_table)
    guess = truth["board3"] @ P.make((0.003, 0.002, 0.0), P.rot_z(np.radians(2)))
    off = truth["board3"] @ P.make((0.012, 0.0, 0.0)) @ np.linalg.inv(truth["board3"]) @ truth["red_button"]
    aligner = EdgeAligner(image, K, T_cam_table)
    _, out = prior_poses(["board3", "red_button"], [0.9, 0.5], [guess, off], T_table_cam, aligner=aligner)
    assert error_mm(out[0], truth["board3"], "board3") < 1.5, aligner.log
    assert error_mm(out[1], truth["red_button"], "red_button") < 2.0, aligner.log


def test_a_board_settled_half_a_pitch_along_is_searched_again(scene, monkeypatch):
    """One end of the board in view, the network's centre 19 mm along it (beyond the first search
    stage's 15 mm): the search settles beyond the next hole, its fit poor (about 3 px). Searched again
    from half a slot pitch either way, as a fit worse than BOARD_RETRY_PX is, it comes back alone."""
    image, K, T_cam_table, truth = scene
    T_table_cam = np.linalg.inv(T_cam_table)
    cut, cut_K = _columns(image, K, T_cam_table, truth["board3"], -0.09, 0.03)
    guess = truth["board3"] @ P.make((0.019, 0.0, 0.0), P.rot_z(np.radians(2)))

    def alone():
        return prior_poses(["board3"], [0.9], [guess], T_table_cam, aligner=EdgeAligner(cut, cut_K, T_cam_table))[1][0]

    assert error_mm(alone(), truth["board3"], "board3") < 1.5
    monkeypatch.setattr(refine, "BOARD_RETRY_PX", np.inf)
    assert error_mm(alone(), truth["board3"], "board3") > 15.0  # the fault it mends
