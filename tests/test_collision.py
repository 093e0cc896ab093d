"""Motions are checked against the world before they run: a board in the way is flown over at the
transit height, and a target inside an obstacle is refused naming the link and the body."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from app.cell import PERCEIVE_Q, Cell
from app.scene import parse_scene
from domains import pose as P
from skills.motion import CollisionError
from skills.scripted import DOWN

SCENE = {"seed": 2, "objects": {"board3": {"xy": [0.45, 0.0], "yaw": 0.0}, "red_button": {"xy": [0.35, 0.25]}}}


@pytest.fixture
def cell():
    c = Cell(parse_scene(SCENE))
    yield c
    c.close()


def believe_truth(cell) -> None:
    """The world model as an exact perception would leave it: every body where it is."""
    objects = {n: (n, cell.pose(n)) for n in cell.bodies}
    cell.model.sync(cell.backend.q(), cell.backend.gripper_width(), objects)


def check_for(cell):
    believe_truth(cell)
    return lambda traj, linear: cell.model.check(traj)


def touched(cell, body) -> bool:
    return bool(pb.getContactPoints(bodyA=cell.robot, bodyB=body, physicsClientId=cell.client))


def test_a_board_in_the_path_is_flown_over_not_hit(cell):
    board = cell.bodies["board3"]
    low = 0.028  # tcp height: the fingertips pass 16 mm above the table, below the board top at 20 mm
    start = P.make((0.45, -0.12, low), P.rot_z(np.pi / 2) @ DOWN)
    goal = P.make((0.45, 0.12, low), P.rot_z(np.pi / 2) @ DOWN)
    cell.motion.move_to(start, "start", check=check_for(cell))
    direct = cell.motion.plan_joint(goal, "goal")
    believe_truth(cell)
    assert cell.model.check(direct) is not None  # the straight joint path would hit the board
    hits = []
    original = cell.step

    def watched_step():
        original()
        hits.append(touched(cell, board))

    cell.arm.step = watched_step
    result = cell.motion.move_to(goal, "across the board", check=check_for(cell))
    assert result.ok and cell.motion.routed == 1
    assert not any(hits)


def test_a_target_inside_a_board_is_refused_and_nothing_moves(cell):
    slot = cell.slot_pose("board3_slot1")
    inside = P.make((0, 0, -0.004)) @ P.make(slot[:3, 3] + [0.0, 0.03, 0.0], DOWN)  # a finger in the board
    before = cell.arm.q()
    with pytest.raises(CollisionError, match=r"(finger_left|finger_right|gripper_base) would come within .* of board3"):
        cell.motion.move_to(inside, "into the board", check=check_for(cell))
    assert np.allclose(cell.arm.q(), before)


def test_the_camera_is_an_obstacle(cell):
    eye = np.array(cell.scene.camera.eye)
    near_camera = P.make(eye + [0.0, 0.0, -0.16], DOWN)
    with pytest.raises(CollisionError, match="camera"):
        cell.motion.move_to(near_camera, "at the camera", check=check_for(cell))


def test_check_restores_the_model_and_leaves_the_world_alone(cell):
    q = cell.arm.q()
    button = cell.pose("red_button")
    believe_truth(cell)
    traj = cell.motion.plan_joint(P.make((0.4, 0.1, 0.1), DOWN))
    cell.model.check(traj)
    assert np.allclose(cell.arm.q(), q) and np.allclose(cell.pose("red_button"), button)
    assert np.allclose(cell.model.arm.q(), q)


def test_the_model_knows_only_what_it_is_told(cell):
    """A body nobody perceived is no obstacle to the model; a body perceived elsewhere is one there."""
    low = 0.028  # fingertips 16 mm above the table, below the board top at 20 mm
    cell.motion.move_to(P.make((0.45, -0.12, low), P.rot_z(np.pi / 2) @ DOWN), "start", check=check_for(cell))
    traj = cell.motion.plan_joint(P.make((0.45, 0.12, low), P.rot_z(np.pi / 2) @ DOWN), "across the board")
    cell.model.sync(cell.backend.q(), cell.backend.gripper_width(), {})
    assert cell.model.check(traj) is None  # the board was not perceived: nothing is in the way
    moved = P.make((0.0, 0.30, 0.0)) @ cell.pose("board3")
    cell.model.sync(cell.backend.q(), cell.backend.gripper_width(), {"board3": ("board3", moved)})
    assert cell.model.check(traj) is None  # perceived 30 cm away: still not in the way
    believe_truth(cell)
    hit = cell.model.check(traj)
    assert hit is not None and hit.body == "board3"


def test_perceive_pose_leaves_the_workspace_free_of_robot_pixels(cell):
    import cv2

    cell.motion.move_joints(PERCEIVE_Q, "perceive_pose")
    frame = cell.render(segmentation=True)
    robot = (frame.segmentation & ((1 << 24) - 1)) == cell.robot
    corners = np.array([[x, y, 0.0] for x, y in [(0.2, -0.42), (0.66, -0.42), (0.66, 0.36), (0.2, 0.36)]])
    cam = P.inverse(cell.camera_pose)
    uv = frame.intrinsics.project(corners @ cam[:3, :3].T + cam[:3, 3]).astype(np.int32)
    workspace = np.zeros(robot.shape, np.uint8)
    cv2.fillPoly(workspace, [uv], 1)
    assert workspace.sum() > 100_000  # the workspace covers much of the image
    assert not (robot & (workspace > 0)).any()
    # ...while a pose over the table does put the robot in view (the test can fail)
    cell.motion.move_to(P.make((0.45, 0.0, 0.15), DOWN), "over the table")
    frame = cell.render(segmentation=True)
    robot = (frame.segmentation & ((1 << 24) - 1)) == cell.robot
    assert (robot & (workspace > 0)).sum() > 1000


def test_a_refused_retreat_after_a_missed_grasp_is_said_and_the_arm_stays(cell):
    """The bench once died here: a miss left the fingertips within the margin of a board, and the
    straight-up retreat was refused by the same policy as every move. The refusal is now part of the
    failure, and nothing is excused to let the arm out."""
    from app.executor import CellExecutor
    from perception.plugin import load
    from perception.scene import SceneManager

    executor = CellExecutor(cell, load("oracle"), SceneManager(cell.scene.object_names))
    executor.perceive()
    for fingertips, refused in ((0.003, True), (0.030, False)):  # above board3's top at 20 mm; margin 5 mm
        tcp = P.make((0.45, 0.0, 0.020 + fingertips + 0.012), P.rot_z(np.pi / 2) @ DOWN)
        cell.motion.move_to(tcp, "over the board")  # placed there unchecked, as the miss had left it
        before = cell.backend.tcp_pose()[:3, 3].copy()
        executor.events.clear()
        why = executor.gripper("close", "red_button")
        assert why.startswith("grasp missed: the fingers closed")
        assert ("the arm stays there" in why and "board3" in why) == refused, why
        moved = np.linalg.norm(cell.backend.tcp_pose()[:3, 3] - before)
        assert (moved < 1e-3) == refused, moved
        assert any(e["event"] == "refused" and e["label"] == "retreat from miss" for e in executor.events) == refused
