"""A board the network places 25-30 mm along and turned 30-60 degrees: the first search stops where
most holes meet, across the board, 16 mm off; searched again from `refine._board_restarts` (half and a
whole slot pitch along, a quarter turn), it is found. Each search is scored with the sides that face
the camera where it settled."""

from __future__ import annotations

import numpy as np
import pytest

from domains import pose as P
from perception import refine
from perception.posenet.resting import prior_poses
from perception.refine import EdgeAligner
from tests.views import error_mm


def _half_pitch_only(fit: np.ndarray, pitch: float) -> list[np.ndarray]:
    """The restarts before session 40 (beyond 2 px): half a slot pitch either way along the fit."""
    return [fit @ P.make((s, 0.0, 0.0)) for s in (pitch / 2, -pitch / 2)]


@pytest.mark.parametrize("along, turn_deg", [(0.025, 30.0), (0.03, 60.0)])
def test_a_board_guessed_half_a_pitch_along_and_turned_is_found(two_boards_view, monkeypatch, along, turn_deg):
    image, K, T_cam_table, truth = two_boards_view
    guess = truth["board2"] @ P.make((along, 0.0, 0.0), P.rot_z(np.radians(turn_deg)))

    def read():
        aligner = EdgeAligner(image, K, T_cam_table)
        labels, out = prior_poses(["board2"], [0.9], [guess], np.linalg.inv(T_cam_table), aligner=aligner)
        return labels[0], error_mm(out[0], truth["board2"], "board2"), aligner.log

    label, error, log = read()
    assert label == "board2" and error < 1.5, log
    monkeypatch.setattr(refine, "_board_restarts", _half_pitch_only)
    monkeypatch.setattr(refine, "BOARD_RETRY_PX", 2.0)
    label, error, log = read()
    assert error > 10.0, log  # the fault it mends: left 16 mm off


def test_a_board_fit_is_costed_with_the_sides_that_face_the_camera_where_it_settled(two_boards_view):
    """Started 80 degrees off, the board is turned back by the first stage, and the sides its start
    turned to the camera are not those turned there where it lies; its fit is scored with the latter,
    as `board_cost` scores a pose, so a restart turned a quarter is weighed against the same edges."""
    image, K, T_cam_table, truth = two_boards_view
    start = truth["board2"] @ P.make((0.004, -0.003, 0.0), P.rot_z(np.radians(80.0)))
    camera = np.linalg.inv(T_cam_table)[:3, 3]
    aligner = EdgeAligner(image, K, T_cam_table)
    found = aligner.board("board2", start)
    assert error_mm(found, truth["board2"], "board2") < 0.5, aligner.log
    seen_from_start = refine._board_points("board2", start, camera)
    seen_there = refine._board_points("board2", found, camera)
    same = seen_from_start.shape == seen_there.shape and np.allclose(seen_from_start, seen_there)
    assert not same  # the start did choose other sides
    assert aligner.log[-1]["edge_px"][1] == pytest.approx(aligner.board_cost("board2", found), abs=1e-3)
