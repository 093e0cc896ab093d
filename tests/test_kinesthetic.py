"""Kinesthetic teaching, with the person's hand simulated as a spring wrench on the tool and the
keys injected as events."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from app.cell import Cell
from app.executor import CellExecutor
from app.kinesthetic import KinestheticTeacher
from app.scene import parse_scene
from app.teach import learn
from domains import pose as P
from perception.oracle import OraclePerception
from perception.scene import SceneManager

SCENE = {"seed": 1, "objects": {"board3": {"xy": [0.45, 0.12], "yaw": -0.3}, "red_button": {"xy": [0.38, -0.05]}}}


@pytest.fixture
def teacher():
    spec = parse_scene(SCENE)
    cell = Cell(spec)
    yield KinestheticTeacher(cell, CellExecutor(cell, OraclePerception(), SceneManager(spec.object_names)))
    cell.close()


def drag_to(teacher: KinestheticTeacher, target: np.ndarray, seconds: float = 3.0) -> None:
    """A hand pulling the tool toward `target`: a Cartesian spring-damper wrench, nothing else."""
    cell = teacher.cell
    link = cell.arm.links["gripper_base"]
    for _ in range(int(seconds * 240)):
        cur = cell.arm.tcp_pose()
        state = pb.getLinkState(cell.robot, cell.arm.tcp_link, computeLinkVelocity=1, physicsClientId=cell.client)
        force = 400 * (target[:3, 3] - cur[:3, 3]) - 40 * np.array(state[6])
        torque = 8 * Rotation.from_matrix(target[:3, :3] @ cur[:3, :3].T).as_rotvec() - 0.8 * np.array(state[7])
        pb.applyExternalForce(
            cell.robot, link, force.tolist(), cur[:3, 3].tolist(), pb.WORLD_FRAME, physicsClientId=cell.client
        )
        pb.applyExternalTorque(cell.robot, link, torque.tolist(), pb.WORLD_FRAME, physicsClientId=cell.client)
        teacher.tick()


def test_gravity_compensation_holds_the_arm_still(teacher):
    start = teacher.cell.arm.tcp_pose()
    teacher.tick(480)
    assert P.error(teacher.cell.arm.tcp_pose(), start)[0] < 1e-4


def test_without_compensation_the_arm_falls(teacher):
    arm = teacher.cell.arm
    start = arm.tcp_pose()
    for _ in range(240):
        for j in arm.joints:
            pb.setJointMotorControl2(arm.body, j, pb.TORQUE_CONTROL, force=0.0, physicsClientId=teacher.cell.client)
        teacher.cell.step()
    assert P.error(arm.tcp_pose(), start)[0] > 0.05


def test_a_dragged_pick_becomes_the_pick_action(teacher):
    button = teacher.cell.pose("red_button")
    grasp = P.make(button[:3, 3] + [0, 0, 0.013], P.rot_x(np.pi))
    above = P.make((0, 0, 0.06)) @ grasp
    drag_to(teacher, above)
    msg = teacher.handle("w")
    assert "relative to red_button" in msg
    drag_to(teacher, grasp)
    teacher.handle("l")
    assert "on red_button" in teacher.handle("c")
    drag_to(teacher, above)
    teacher.handle("l")
    assert "'pick_small' ended" in teacher.handle("e")
    assert "1 action(s)" in teacher.handle("q") and teacher.finished
    (action,) = learn(teacher.recorded)
    assert {str(a) for a in action.schema.add} == {"is_grasped(?smallbutton, ?gripper)"}
    assert {str(a) for a in action.schema.preconditions} == {"is_gripper_empty(?gripper)", "is_on_table(?smallbutton)"}
    # the recorded waypoint is where the tool really was, relative to the button as perceived
    rel = action.steps[1].relative
    assert np.linalg.norm(rel[:3, 3] - [0, 0, 0.013]) < 0.003
    assert teacher.cell.held_object() == "red_button"


def test_reference_cycles_and_unknown_keys_explain_themselves(teacher):
    assert teacher.handle("r") == "reference: red_button"
    assert "unknown key 'x'; keys: w=waypoint" in teacher.handle("x")
    assert teacher.handle("e") == "nothing recorded in this action yet"
