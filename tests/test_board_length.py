"""Which board is which, from the image: the two boards are one grey block in two lengths, and a
network that reads one as the other is corrected by the edges, or, where the image's edge hides what
tells them apart, by the inventory's one board of each length, and a pair the network named the
other way round is read back; and a look-alike whose face lies beyond the image's edge is not named
from its body."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import Placement
from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS
from perception.posenet import resting
from perception.posenet.resting import prior_poses, read_faces
from perception.refine import EdgeAligner
from perception.visibility import face_px_in_frame
from tests.views import error_mm, table_view

# the board3 runs across the image (the camera looks along the world x axis), so one column cuts it
SPOTS = {"board2": ((0.42, 0.14), 0.3), "board3": ((0.46, -0.12), -np.pi / 2 + 0.1)}


@pytest.fixture(scope="module")
def scene():
    return table_view(Placement(name, xy, yaw, "flat") for name, (xy, yaw) in SPOTS.items())


def _read_as(truth: np.ndarray, as_name: str, true_name: str, end: float) -> np.ndarray:
    """The pose a network gives when it takes board `true_name` for `as_name`: the other outline on the
    same holes (slid half the length difference towards one `end`, +-1), a few mm and degrees off."""
    half = (BOARDS[true_name].size[0] - BOARDS[as_name].size[0]) / 2
    return P.make((0.003, -0.002, 0.0)) @ truth @ P.make((end * half, 0.0, 0.0), P.rot_z(np.radians(4)))


def test_a_board_taken_for_the_other_length_is_named_by_its_edges(scene):
    image, K, T_cam_table, truth = scene
    T_table_cam = np.linalg.inv(T_cam_table)
    for true_name, as_name in (("board3", "board2"), ("board2", "board3")):
        for end in (1.0, -1.0):
            aligner = EdgeAligner(image, K, T_cam_table)
            guess = _read_as(truth[true_name], as_name, true_name, end)
            labels, poses = prior_poses([as_name], [0.9], [guess], T_table_cam, aligner=aligner)
            assert labels == [true_name], (true_name, end, aligner.log)
            assert error_mm(poses[0], truth[true_name], true_name) < 1.5
    # a board read with its own name keeps it
    for name in BOARDS:
        guess = P.make((0.003, -0.002, 0.0)) @ truth[name] @ P.make(rotation=P.rot_z(np.radians(4)))
        labels, poses = prior_poses([name], [0.9], [guess], T_table_cam, aligner=EdgeAligner(image, K, T_cam_table))
        assert labels == [name] and error_mm(poses[0], truth[name], name) < 1.5


def test_a_board_in_full_view_fitted_as_the_other_length_on_its_middle_is_named_and_placed(scene):
    """A board in full view whose fit with the other length's outline settled on its middle (both
    ends between the true ones: the fresh near AR set, seed 23, a board3 in full view read board2):
    neither slide to an end is the board, the outline left centred is, and it is named and placed."""
    image, K, T_cam_table, truth = scene
    for true_name, as_name in (("board3", "board2"), ("board2", "board3")):
        aligner = EdgeAligner(image, K, T_cam_table)
        middle = P.make((0.001, -0.001, 0.0)) @ truth[true_name] @ P.make(rotation=P.rot_z(np.radians(1)))
        label, pose, _ = aligner.board_length(as_name, middle)
        assert label == true_name, (true_name, aligner.log)
        assert error_mm(pose, truth[true_name], true_name) < 1.5


def _cut_past_the_holes(image, K, T_cam_table, board3):
    """The image cut where the board3 leaves it between its middle hole and where a board2 on its first
    two holes would end (20 mm from the middle of the board along it): what stays in the image is
    either board's. Returns the cut image and its intrinsics."""
    ends = [(T_cam_table @ board3 @ np.array([x, 0.0, 0.0, 1.0]))[:3] for x in (0.02, 0.08)]
    u = [K[0, 0] * p[0] / p[2] + K[0, 2] for p in ends]
    assert abs(u[1] - u[0]) > 20, "the board must run across the image for a straight cut"
    cut = int(round(u[0]))
    if u[1] > u[0]:  # the third hole is to the right: keep the left
        return np.ascontiguousarray(image[:, :cut]), K
    K2 = K.copy()
    K2[0, 2] -= cut
    return np.ascontiguousarray(image[:, cut:]), K2


def test_a_board_the_image_edge_cuts_past_its_holes_is_named_by_the_inventory(scene):
    image, K, T_cam_table, truth = scene
    T_table_cam = np.linalg.inv(T_cam_table)
    cut_image, cut_K = _cut_past_the_holes(image, K, T_cam_table, truth["board3"])
    guesses = [
        P.make((0.002, 0.001, 0.0)) @ truth["board2"],  # the whole board2, read right
        _read_as(truth["board3"], "board2", "board3", -1.0),  # the cut board3 on its first two holes
    ]
    labels, poses = prior_poses(
        ["board2", "board2"],
        [0.8, 0.9],  # the cut one scores higher: which to rename is the edges' call, not the scores'
        guesses,
        T_table_cam,
        aligner=EdgeAligner(cut_image, cut_K, T_cam_table),
        inventory=("board2", "board3"),
    )
    assert labels == ["board2", "board3"]
    assert error_mm(poses[1], truth["board3"], "board3") < 2.0
    assert error_mm(poses[0], truth["board2"], "board2") < 1.5


def test_a_weak_detection_of_the_other_board_does_not_hide_it(scene):
    """The evaluation keeps detections down to a score of 0.05: a weak, stray one with the missing
    board's name (here on the bare table) is not that board seen, and the cut board is still named."""
    image, K, T_cam_table, truth = scene
    T_table_cam = np.linalg.inv(T_cam_table)
    cut_image, cut_K = _cut_past_the_holes(image, K, T_cam_table, truth["board3"])
    guesses = [
        P.make((0.002, 0.001, 0.0)) @ truth["board2"],
        _read_as(truth["board3"], "board2", "board3", -1.0),
        P.make((0.25, 0.0, truth["board2"][2, 3]), P.rot_z(0.4)),  # a stray board3 at 0.07
    ]
    labels, poses = prior_poses(
        ["board2", "board2", "board3"],
        [0.8, 0.9, 0.07],
        guesses,
        T_table_cam,
        aligner=EdgeAligner(cut_image, cut_K, T_cam_table),
        inventory=("board2", "board3"),
    )
    assert labels[:2] == ["board2", "board3"]
    assert error_mm(poses[1], truth["board3"], "board3") < 2.0


# `two_boards_view` (conftest) cut at CUT_COLUMN: the image holds board3's last two holes and its end
# (a board2 fits it as well as a board3), and all of board2
CUT_COLUMN = 470
INVENTORY = ("board2", "board3")


def _read_pair(scene, labels):
    image, K, T_cam_table, truth = scene
    cut = np.ascontiguousarray(image[:, CUT_COLUMN:])
    cut_K = K.copy()
    cut_K[0, 2] -= CUT_COLUMN
    guesses = [truth["board3"] @ P.make((0.004, 0.002, 0.0)), truth["board2"] @ P.make((0.003, -0.002, 0.0))]
    aligner = EdgeAligner(cut, cut_K, T_cam_table)
    read, out = prior_poses(
        labels, [0.9, 0.8], guesses, np.linalg.inv(T_cam_table), aligner=aligner, inventory=INVENTORY
    )
    errors = [error_mm(pose, truth[name], name) for pose, name in zip(out, ("board3", "board2"), strict=True)]
    return read, errors, aligner.log


@pytest.mark.parametrize("rule", ["named", "pair"])
def test_a_pair_named_the_other_way_round_is_read_back(two_boards_view, monkeypatch, rule):
    """The full board2 named board3 reads as a board2 by its own edges, and then both carry one name:
    the cut board3, which fits either length, is the one renamed (`_one_of_each` with
    NAMED_MARGIN_PX); or, the names left crossed, the two fit better the other way round together
    (`_swapped_pair`). Either rule alone reads the pair back; without both it stays crossed."""
    if rule == "pair":
        monkeypatch.setattr(resting, "NAMED_MARGIN_PX", np.inf)
    else:
        monkeypatch.setattr(resting, "_swapped_pair", lambda *args: None)
    labels, errors, log = _read_pair(two_boards_view, ["board2", "board3"])
    assert labels == ["board3", "board2"] and max(errors) < 1.5, (labels, errors, log)


def test_without_them_the_pair_stays_crossed(two_boards_view, monkeypatch):
    monkeypatch.setattr(resting, "NAMED_MARGIN_PX", np.inf)
    monkeypatch.setattr(resting, "_swapped_pair", lambda *args: None)
    labels, errors, log = _read_pair(two_boards_view, ["board2", "board3"])
    assert labels == ["board2", "board3"] and min(errors) > 15.0, (labels, errors, log)


def test_a_pair_read_right_stays(two_boards_view):
    labels, errors, log = _read_pair(two_boards_view, ["board3", "board2"])
    assert labels == ["board3", "board2"] and max(errors) < 1.5, (labels, errors, log)


def test_a_look_alike_whose_face_is_beyond_the_image_edge_is_unknown():
    """A red button standing 0.5 m in front of the camera; a blank image: while the face is in the image
    it is read and shows no design, so no look-alike is there (None: not a part); once the face has left
    the image it is not read, and the part is `unknown_button`."""
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    image = np.full((480, 640, 3), 128, np.uint8)
    # the camera looks down along -z of the table; table frame = camera frame turned to face it
    T_cam_table = P.make((0.0, 0.0, 0.5), P.rot_x(np.pi))
    spec = BUTTONS["red_button"]
    inside = P.make((0.0, 0.0, spec.height / 2))
    beyond = P.make((0.5 * 640 / 600 * 0.5 + 0.004, 0.0, spec.height / 2))  # face centre past the right edge
    for pose, expected in ((inside, None), (beyond, "unknown_button")):
        px = face_px_in_frame(T_cam_table @ pose, spec.face_centre, spec.head.radius, K, image.shape[:2])
        labels, _ = read_faces(["red_button"], [pose], T_cam_table, image=image, K=K)
        assert labels == [expected], (expected, px)
    assert face_px_in_frame(T_cam_table @ inside, spec.face_centre, spec.head.radius, K, (480, 640)) > 1000
