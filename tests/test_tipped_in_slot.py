"""A button tipped in its hole is not read as seated. The slot rule seats every button standing over a
slot; the opening fingers once walked the safety button 6 mm up its hole and tipped it 37 degrees, the
plugin read it seated, and the tree ended believing an insertion the simulator did not show
(bench/solve insert_one seed 67). Its head's outline does not fit the seat, so it is searched tipped."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from app.scene import CameraSpec, Placement
from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS
from perception.plugin import Detection
from perception.posenet import resting
from perception.posenet.resting import prior_poses
from perception.refine import EdgeAligner
from perception.scene import SceneManager
from tests.views import table_view

BUTTON, SLOT = "safety_button", "board3_slot2"
PLACED = (
    Placement("board3", (0.46, -0.12), -np.pi / 2 + 0.1, "flat"),
    Placement(BUTTON, slot=SLOT),
)
TILT, RISE = np.radians(35.0), 0.007  # as seed 67's: 37 degrees, the centre 7 mm above its seat


def _tip(cell) -> None:
    seat = cell.pose(BUTTON)
    lean = P.make(seat[:3, 3] + [0.0, 0.0, RISE], P.rot_x(TILT) @ seat[:3, :3])
    pos, quat = P.to_xyz_quat(lean)
    pb.resetBasePositionAndOrientation(cell.bodies[BUTTON], pos, quat, physicsClientId=cell.client)


@pytest.fixture(scope="module")
def tipped():
    return table_view(PLACED, arrange=_tip)


@pytest.fixture(scope="module")
def seated():
    return table_view(PLACED)


def _read(view):
    """The support prior with edge alignment on a network reading 2 mm off the button's true centre,
    upright (the network rates tilt poorly): the pose it settles on and the scene manager's slot atoms."""
    image, K, T_cam_table, truth = view
    upright = P.make(truth[BUTTON][:3, 3] + [0.002, -0.001, 0.0], np.eye(3))
    aligner = EdgeAligner(image, K, T_cam_table)
    _, out = prior_poses(
        ["board3", BUTTON], [0.9, 0.8], [truth["board3"], upright], np.linalg.inv(T_cam_table), aligner=aligner
    )
    dets = [Detection(n, pose, 0.9, n) for n, pose in zip(("board3", BUTTON), out, strict=True)]
    state = SceneManager(("board3", BUTTON)).state(dets)
    return out[1], {str(a) for a in state if a.predicate == "is_button_in_slot"}, aligner


def test_a_button_tipped_in_its_hole_is_not_read_seated(tipped):
    pose, in_slot, aligner = _read(tipped)
    assert in_slot == set(), aligner.log
    tilt = np.degrees(np.arccos(pose[2, 2]))
    assert abs(tilt - np.degrees(TILT)) < 8.0, aligner.log  # the tilt is read
    # where it is, less well: the outline's size says little of its depth along the camera's ray (8 mm)
    assert np.linalg.norm(pose[:3, 3] - tipped[3][BUTTON][:3, 3]) < 0.012, aligner.log


def test_without_the_check_the_slot_rule_reads_it_seated(tipped, monkeypatch):
    monkeypatch.setattr(resting, "SEAT_DOUBT_PX", np.inf)
    _, in_slot, aligner = _read(tipped)
    assert in_slot == {f"is_button_in_slot({BUTTON}, {SLOT})"}, aligner.log


def test_a_seated_button_stays_seated(seated):
    pose, in_slot, aligner = _read(seated)
    assert in_slot == {f"is_button_in_slot({BUTTON}, {SLOT})"}, aligner.log
    assert not any("seat_px" in e for e in aligner.log)  # its head fits the seat: never doubted
    slot = BOARDS["board3"].slot_poses(seated[3]["board3"])[SLOT]  # table frame, as the cell's slot_pose
    assert np.linalg.norm(pose[:3, 3] - BUTTONS[BUTTON].seated_pose(slot)[:3, 3]) < 0.002


# The arrow: a look-alike whose face the slot test reads as evidence (`resting.SEAT_FACE_EVIDENCE`).
ARROW_PLACED = (Placement("board2", (0.46, -0.12), 0.1, "flat"), Placement("arrow_button", slot="board2_slot1"))
ARROW_TILT = np.radians(20.0)  # leaning along the board: where the seat puts the face, it reads the arrow weakly


def _tip_arrow(cell) -> None:
    seat = cell.pose("arrow_button")
    lean = P.rot_z(np.pi / 2) @ P.rot_x(ARROW_TILT) @ P.rot_z(-np.pi / 2)
    pos, quat = P.to_xyz_quat(P.make(seat[:3, 3] + [0.0, 0.0, RISE], lean[:3, :3] @ seat[:3, :3]))
    pb.resetBasePositionAndOrientation(cell.bodies["arrow_button"], pos, quat, physicsClientId=cell.client)


def _read_arrow(view, placed=ARROW_PLACED):
    """As `_read`, for the arrow in board2's first slot (and whatever else `placed` seats)."""
    image, K, T_cam_table, truth = view
    names = [p.name for p in placed]
    upright = P.make(truth["arrow_button"][:3, 3] + [0.002, -0.001, 0.0], np.eye(3))
    guesses = [upright if n == "arrow_button" else truth[n] for n in names]
    aligner = EdgeAligner(image, K, T_cam_table)
    _, out = prior_poses(names, [0.9] * len(names), guesses, np.linalg.inv(T_cam_table), aligner=aligner)
    dets = [Detection(n, pose, 0.9, n) for n, pose in zip(names, out, strict=True)]
    state = SceneManager(tuple(names)).state(dets)
    in_slot = {str(a) for a in state if a.predicate == "is_button_in_slot" and "arrow_button" in str(a)}
    return in_slot, aligner


def test_a_tipped_arrow_whose_seat_reads_its_face_weakly_is_not_read_seated():
    """Where the seat puts the face of an arrow tipped 20 degrees, the face reads the arrow, confidently
    but weakly (1.66 where seated faces read 2.7-6): a design alone does not keep the seat."""
    in_slot, aligner = _read_arrow(table_view(ARROW_PLACED, arrange=_tip_arrow))
    assert in_slot == set(), aligner.log
    face = next(e["face"] for e in aligner.log if "face" in e)
    assert 1.2 < face["seated"] < resting.SEAT_FACE_EVIDENCE, aligner.log


NEAR_PLACED = (
    Placement("board2", (0.45, -0.03), -0.3, "flat"),
    Placement("arrow_button", slot="board2_slot1"),
    Placement("red_button", slot="board2_slot2"),
)
NEAR = CameraSpec(eye=(0.66, -0.03, 0.25), target=(0.43, -0.03, 0.0))


@pytest.fixture(scope="module")
def seated_near():
    """A seated arrow before the red button, seen close: its head outline fits 1.15 px at the seat and
    0.9 tipped 42 degrees in its hole, the face plainly the arrow at the seat and no design tipped."""
    return table_view(NEAR_PLACED, camera=NEAR)


@pytest.mark.parametrize("face_counts", [True, False])
def test_a_seated_arrow_whose_face_reads_plainly_stays_seated_where_its_outline_is_doubted(
    seated_near, monkeypatch, face_counts
):
    # the doubt lowered to where this seat's outline is doubted and the tipped pose wins on edges, as a
    # part behind the head does at the shipped thresholds (fresh near AR set, seed 24, test 3 / 9)
    monkeypatch.setattr(resting, "SEAT_DOUBT_PX", 0.9)
    monkeypatch.setattr(resting, "TIPPED_MARGIN_PX", 0.2)
    if not face_counts:
        monkeypatch.setattr(resting, "SEAT_FACE_EVIDENCE", np.inf)
    in_slot, aligner = _read_arrow(seated_near, NEAR_PLACED)
    assert any("seat_px" in e for e in aligner.log), aligner.log  # doubted, and searched tipped
    seated = {"is_button_in_slot(arrow_button, board2_slot1)"}
    assert in_slot == (seated if face_counts else set()), aligner.log
