"""A button tipped in its hole is not read as seated. The slot rule seats every button standing over a
slot; the opening fingers once walked the safety button 6 mm up its hole and tipped it 37 degrees, the
plugin read it seated, and the tree ended believing an insertion the simulator did not show
(bench/solve insert_one seed 67). Its head's outline does not fit the seat, so it is searched tipped."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from app.scene import Placement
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
