"""The cell's motion reaches where it is told, grasps only what both fingers touch, and inserts for real.

Success is judged from simulator truth after release and a one-second wait.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.cell import Cell
from app.scene import parse_scene
from app.scripted import pick_and_insert
from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS
from skills.ik import UnreachableError
from skills.scripted import DOWN

SCENE = {
    "seed": 1,
    "objects": {
        "board2": {"xy": [0.45, -0.15], "yaw": 0.3},
        "board3": {"xy": [0.45, 0.12], "yaw": -0.4},
        "red_button": {"xy": [0.36, -0.02], "yaw": 0.2},
        "arrow_button": {"xy": [0.55, 0.0]},
        "safety_button": {"xy": [0.35, 0.24]},
    },
}
SLOTS = [s for b in BOARDS.values() for s in b.slot_names]


@pytest.fixture
def cell():
    c = Cell(parse_scene(SCENE))
    yield c
    c.close()


@pytest.mark.parametrize(("button", "slot"), list(zip([*BUTTONS, "red_button", "arrow_button"], SLOTS, strict=True)))
def test_pick_from_table_and_insert_into_every_slot(cell, button, slot):
    result = pick_and_insert(cell, button, slot)
    assert result.picked, f"grasp of {button} missed"
    assert result.seat.within(0.0015, np.radians(3.0)), result.seat
    assert result.inserted
    assert cell.held_object() is None


def test_moves_end_within_one_millimetre(cell):
    target = P.make((0.45, 0.0, 0.15), P.rot_z(0.7) @ DOWN)
    result = cell.motion.move_to(target, "check")
    dp, dr = P.error(cell.arm.tcp_pose(), target)
    assert result.ok and dp < 1e-3 and dr < np.radians(0.5)
    line = cell.motion.move_linear(P.make((0, 0, -0.1)) @ target, "down")
    assert line.ok


def test_closing_on_nothing_is_a_miss(cell):
    cell.motion.move_to(P.make((0.45, -0.3, 0.05), DOWN), "empty table")
    grasp = cell.gripper.close()
    assert grasp.missed and grasp.held is None
    assert grasp.width < 0.002
    assert cell.held_object() is None


def test_unreachable_target_leaves_the_robot_where_it_was(cell):
    before = cell.arm.q()
    with pytest.raises(UnreachableError, match="behind-the-moon"):
        cell.motion.move_to(P.make((2.0, 0.0, 0.1), DOWN), "behind-the-moon")
    assert np.allclose(cell.arm.q(), before, atol=1e-9)


def test_the_grasp_lets_go_once_the_pads_have_left_the_part(cell, monkeypatch):
    """The grasp constraint stands in for the pads' friction, so it must outlast their contact: removed
    while the pads still press into the head, it left the part to pybullet's penetration push-out
    against the other pad (bench/solve three seed 7 on posenet: the safety button walked out of its
    hole). Both pads touch the head when the fingers close; neither when the grasp lets go, and the
    part hangs where it was held until then."""
    import pybullet as pb

    from skills.scripted import pick, top_down_tcp

    spec = BUTTONS["safety_button"]
    result = pick(cell.motion, cell.gripper, top_down_tcp(spec, cell.pose("safety_button"), 0.3))
    assert result.ok
    body = cell.bodies["safety_button"]
    gripper = cell.gripper
    assert all(body in gripper._touching(j) for j in gripper.fingers)
    held_at = cell.pose("safety_button")
    at_release = {}
    remove = pb.removeConstraint

    def spy(constraint, physicsClientId):
        at_release["touching"] = [body in gripper._touching(j) for j in gripper.fingers]
        at_release["moved_mm"] = float(np.linalg.norm(cell.pose("safety_button")[:3, 3] - held_at[:3, 3]) * 1000)
        return remove(constraint, physicsClientId=physicsClientId)

    monkeypatch.setattr(pb, "removeConstraint", spy)
    gripper.open()
    assert at_release["touching"] == [False, False]
    assert at_release["moved_mm"] < 0.5
    assert gripper.held is None


@pytest.mark.parametrize("clamp", [True, False])
def test_a_seated_button_gripped_off_centre_is_held_once_it_comes_free_of_its_hole(monkeypatch, clamp):
    """Closing 2 mm off a seated button's centre, the near pad stops on its head and the far one short of
    it, since the hole holds the button still: no grasp yet. The valve keeps pressing, so once the lift
    draws the stem clear the button slides onto the far pad and is held (`Gripper.clamp`); judged only at
    the closing, the part rose between the pads while the grasp model, and the success judge with it,
    said the hand was empty. The arm without the clamp is the check that the test can fail."""
    from app.judge import truth_state
    from domains.atoms import Atom
    from skills.gripper import Gripper
    from skills.scripted import APPROACH, top_down_tcp

    if not clamp:
        monkeypatch.setattr(Gripper, "clamp", lambda self: False)
    scene = {**SCENE, "objects": {**SCENE["objects"], "red_button": {"slot": "board2_slot1"}}}
    with Cell(parse_scene(scene)) as cell:
        seated = cell.pose("red_button")
        grasp = top_down_tcp(BUTTONS["red_button"], seated, 0.3 + np.pi / 2) @ P.make((0, 0.002, 0))
        above = P.make((0, 0, APPROACH)) @ grasp
        cell.motion.move_to(above, "pre-grasp")
        cell.motion.move_linear(grasp, "grasp")
        closing = cell.gripper.close()
        assert closing.held is None and closing.width > 0.02  # one pad on the head, the width says "a part"
        cell.motion.move_linear(above, "lift")
        assert cell.pose("red_button")[2, 3] - seated[2, 3] > 0.05  # it rose with the hand either way
        held = Atom("is_grasped", ("red_button", "gripper")) in truth_state(cell)
        assert held == clamp
        assert (cell.held_object() == "red_button") == clamp


def test_a_fingertip_standing_on_a_part_and_the_other_pad_on_its_side_is_no_grasp(cell):
    """Both pads touching one body is not a pinch: one fingertip can stand on a part's top while the other
    pad meets its side (bench/solve slot_to_slot at 2 mm, session 45: board3 "held" so), and nothing holds
    it when the arm lifts. A stepped block between the open fingers: the left tip pressed on its low
    step's top (pinned there by friction, as board3's top held the fingertip at 443 N), the right pad
    against its tall side. Both pads touch the block; only the right presses along the closing axis, so
    the closing is a miss."""
    import pybullet as pb

    tcp = P.make((0.45, -0.3, 0.12), DOWN)
    assert cell.motion.move_to(tcp, "above an empty table").ok
    c = cell.client
    steps = {  # in the tcp frame (z towards the fingertips, 12 mm past it; the left finger opens along +y)
        "tall side": ((0.02, 0.0101, 0.02), (0.0, -0.0151, 0.01)),  # y -25.2..-5 mm: 0.2 mm into the right pad
        "low step": ((0.02, 0.0225, 0.01), (0.0, 0.0175, 0.0217)),  # y -5..40 mm, its top 0.3 mm into the tip
    }
    shapes = [pb.createCollisionShape(pb.GEOM_BOX, halfExtents=h, physicsClientId=c) for h, _ in steps.values()]
    pos, quat = P.to_xyz_quat(cell.arm.tcp_pose())
    block = pb.createMultiBody(
        0,
        -1,
        basePosition=pos,
        baseOrientation=quat,
        linkMasses=[0, 0],
        linkCollisionShapeIndices=shapes,
        linkVisualShapeIndices=[-1, -1],
        linkPositions=[o for _, o in steps.values()],
        linkOrientations=[(0, 0, 0, 1)] * 2,
        linkInertialFramePositions=[(0, 0, 0)] * 2,
        linkInertialFrameOrientations=[(0, 0, 0, 1)] * 2,
        linkParentIndices=[0, 0],
        linkJointTypes=[pb.JOINT_FIXED] * 2,
        linkJointAxis=[(0, 0, 0)] * 2,
        physicsClientId=c,
    )
    grasp = cell.gripper.close()
    gripper = cell.gripper
    assert all(block in gripper._touching(j) for j in gripper.fingers)  # the old test's grasp
    assert grasp.width > 0.045  # the pinned tip held both fingers open (the gear couples them)
    assert grasp.missed and cell.gripper.held is None
