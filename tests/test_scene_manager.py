"""The scene manager: distances, thresholds and the double-check rule, on hand-placed detections."""

from __future__ import annotations

import numpy as np
import pytest

from domains import pose as P
from domains.atoms import Atom
from domains.buttons.catalogue import BOARDS, BUTTONS
from perception.plugin import Detection
from perception.scene import SceneManager, ads_distance

INVENTORY = ["board3", "red_button", "arrow_button", "safety_button"]
BOARD = P.make((0.45, 0.1, 0.01), P.rot_z(0.3))
SLOTS = BOARDS["board3"].slot_poses(BOARD)


def seated(button: str, slot: str, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    return P.make(offset) @ BUTTONS[button].seated_pose(SLOTS[slot])


def on_table(button: str, xy) -> np.ndarray:
    return P.make((*xy, BUTTONS[button].height / 2))


def dets(**poses) -> list[Detection]:
    return [Detection(n, p, 1.0, n) for n, p in poses.items()]


@pytest.mark.parametrize("metric", ["seated", "cc", "ads"])
def test_state_from_detections(metric):
    d = dets(
        board3=BOARD,
        red_button=seated("red_button", "board3_slot2"),
        arrow_button=seated("arrow_button", "board3_slot3", (0.002, 0, 0)),
        safety_button=on_table("safety_button", (0.3, -0.1)),
    )
    state = SceneManager(INVENTORY, metric).state(d)
    assert state == {
        Atom("is_gripper_empty", ("gripper",)),
        Atom("is_button_in_slot", ("red_button", "board3_slot2")),
        Atom("is_button_in_slot", ("arrow_button", "board3_slot3")),
        Atom("is_slot_empty", ("board3_slot1",)),
        Atom("is_on_table", ("safety_button",)),
    }


@pytest.mark.parametrize("metric", ["cc", "ads"])
def test_double_check_keeps_only_mutual_nearest(metric):
    # both small buttons near slot 1; the arrow's nearest slot is slot 1, but slot 1's nearest is red
    d = dets(
        board3=BOARD,
        red_button=seated("red_button", "board3_slot1", (0.001, 0, 0)),
        arrow_button=seated("arrow_button", "board3_slot1", (0, 0.006, 0)),
    )
    manager = SceneManager(INVENTORY, metric, threshold=0.02)
    assert [(a.button, a.slot) for a in manager.assignments(d)] == [("red_button", "board3_slot1")]
    state = manager.state(d)
    assert Atom("is_button_in_slot", ("arrow_button", "board3_slot1")) not in state
    assert Atom("is_slot_empty", ("board3_slot2",)) in state


def test_seated_test_refuses_a_tipped_or_jammed_button():
    tipped = seated("red_button", "board3_slot2") @ P.make(rotation=P.rot_x(np.radians(8)))
    jammed = seated("arrow_button", "board3_slot3", (0, 0, 0.004))
    manager = SceneManager(INVENTORY, "seated")
    assert not manager.assignments(dets(board3=BOARD, red_button=tipped, arrow_button=jammed))
    assert SceneManager(INVENTORY, "cc").assignments(dets(board3=BOARD, red_button=tipped, arrow_button=jammed))


def test_threshold_decides():
    d = dets(board3=BOARD, red_button=seated("red_button", "board3_slot2", (0, 0, 0.012)))  # jammed 12 mm up
    assert not SceneManager(INVENTORY, "cc", threshold=0.010).assignments(d)
    assert SceneManager(INVENTORY, "cc", threshold=0.015).assignments(d)


def test_ads_distance_properties():
    pose = seated("red_button", "board3_slot2")
    # 0 up to the distance table's interpolation between model points (0.25 mm grid): microns
    assert ads_distance("red_button", pose, pose) == pytest.approx(0.0, abs=5e-5)
    spun = pose @ P.make(rotation=P.rot_z(1.0))
    assert ads_distance("red_button", spun, pose) < 0.001  # symmetric about its axis: spin barely counts
    shifted = P.make((0.004, 0, 0)) @ pose
    # points on the flat faces slide onto the other pose's faces: well under the 4 mm, but not zero
    assert 0.0015 < ads_distance("red_button", shifted, pose) < 0.0045


def test_gripper_atoms_come_from_belief_and_finger_width():
    d = dets(board3=BOARD, red_button=P.make((0.4, 0, 0.2)))
    manager = SceneManager(INVENTORY)
    held = manager.state(d, believed_held="red_button", finger_width=0.028)
    assert Atom("is_grasped", ("red_button", "gripper")) in held
    assert Atom("is_gripper_empty", ("gripper",)) not in held
    dropped = manager.state(d, believed_held="red_button", finger_width=0.0005)
    assert Atom("is_gripper_empty", ("gripper",)) in dropped


def test_button_on_its_side_or_missing_gets_no_location():
    side = P.make((0.3, 0.0, 0.0)) @ BUTTONS["red_button"].resting_poses[1].pose
    state = SceneManager(INVENTORY).state(dets(board3=BOARD, red_button=side))
    assert not any("red_button" in a.args for a in state)
    assert not any("arrow_button" in a.args for a in state)  # not detected at all


def test_revolved_lookup_ads_agrees_with_the_kdtree_reference():
    from scipy.spatial.transform import Rotation

    from domains import pose as P
    from perception.scene import ads_distance, ads_distance_kdtree

    rng = np.random.default_rng(0)
    diffs = []
    for k in range(120):
        T = P.make(rng.normal(0, 0.004 * (1 + k % 4), 3), Rotation.from_rotvec(rng.normal(0, 0.12, 3)).as_matrix())
        for button in ("red_button", "safety_button"):
            diffs.append(ads_distance(button, np.eye(4), T) - ads_distance_kdtree(button, np.eye(4), T))
    assert np.max(np.abs(diffs)) < 1e-3 and abs(np.mean(diffs)) < 3e-4
    far = P.make((0.5, 0.0, 0.0))  # beyond the table: still far, and growing with distance
    assert ads_distance("red_button", np.eye(4), far) > 0.45


def test_every_part_names_slots_by_the_world_frame_rule_whatever_end_the_board_shows():
    """A board turned by its 180-degree symmetry looks the same; its slot 1 stays the end with the
    smaller world x in the scene manager (so in oracle and posenet), the success judge and placement."""
    from app.cell import Cell
    from app.judge import truth_state
    from app.scene import Placement, SceneSpec
    from perception.placement import PlacementConfig, PlacementLog, place_objects

    board = BOARDS["board3"]
    turned = BOARD @ P.make(rotation=P.rot_z(np.pi))
    slots_a, slots_b = board.slot_poses(BOARD), board.slot_poses(turned)
    for name in board.slot_names:
        assert np.allclose(slots_a[name][:3, 3], slots_b[name][:3, 3])
    x = [slots_b[n][0, 3] for n in board.slot_names]
    assert x == sorted(x)  # slot 1 at the smaller x
    button = BUTTONS["red_button"].seated_pose(slots_a["board3_slot1"])
    for pose in (BOARD, turned):
        state = SceneManager(INVENTORY).state(dets(board3=pose, red_button=button))
        assert Atom("is_button_in_slot", ("red_button", "board3_slot1")) in state

    spec = SceneSpec(
        seed=0, placements=(Placement("board3", (0.45, 0.0), 0.0), Placement("red_button", slot="board3_slot1"))
    )
    with Cell(spec) as cell:
        before = truth_state(cell)
        import pybullet as pb

        pos, quat = pb.getBasePositionAndOrientation(cell.bodies["board3"], physicsClientId=cell.client)
        turn = pb.getQuaternionFromEuler((0, 0, np.pi))
        _, q2 = pb.multiplyTransforms((0, 0, 0), quat, (0, 0, 0), turn)
        pb.resetBasePositionAndOrientation(cell.bodies["board3"], pos, q2, physicsClientId=cell.client)
        after = truth_state(cell)
    assert Atom("is_button_in_slot", ("red_button", "board3_slot1")) in before
    assert Atom("is_button_in_slot", ("red_button", "board3_slot1")) in after

    rng = np.random.default_rng(3)
    cfg = PlacementConfig(yaw=(np.pi - 0.2, np.pi + 0.2), slot_probability=1.0)
    placed = place_objects(["board3", "red_button"], rng, cfg, PlacementLog())
    seat = next(p for p in placed if p.name == "red_button")
    boardp = next(p for p in placed if p.name == "board3")
    assert seat.slot is not None
    slot_x = {n: pz[0, 3] for n, pz in board.slot_poses(boardp.on_surface).items()}
    assert list(slot_x) == sorted(slot_x, key=slot_x.get)
