"""The success judge: which atoms hold in simulator truth, by geometric tests on true poses.

This is what exit codes and success rates are computed from, never the robot's own belief: a button
is in a slot only if it is seated there (within 1.5 mm and 3 degrees of its seated pose, yaw aside),
held only if the grasp holds it and it is still between the fingers.
"""

from __future__ import annotations

import numpy as np

from app.cell import Cell
from domains.atoms import Atom
from domains.buttons.catalogue import BOARDS, BUTTONS, GRIPPER
from domains.objects import seat_error

SEATED_POSITION = 0.0015  # m
SEATED_TILT = np.radians(3.0)
SLOT_OCCUPIED_DISTANCE = 0.015  # m from the seated centre: anything this close blocks the slot
ON_TABLE_HEIGHT = 0.003  # m
HELD_DISTANCE = 0.03  # m between the tcp and a held part's centre


def truth_state(cell: Cell) -> frozenset:
    atoms: set[Atom] = set()
    held = cell.held_object()
    if held is not None and np.linalg.norm(cell.pose(held)[:3, 3] - cell.arm.tcp_pose()[:3, 3]) > HELD_DISTANCE:
        held = None  # the grasp constraint was torn: the part is no longer between the fingers
    if cell.gripper.held is None:
        atoms.add(Atom("is_gripper_empty", (GRIPPER,)))
    elif held is not None:
        atoms.add(Atom("is_grasped", (held, GRIPPER)))
    buttons = [b for b in cell.scene.object_names if b in BUTTONS]
    boards = [b for b in cell.scene.object_names if b in BOARDS]
    seated: set[str] = set()
    for board in boards:
        for slot, slot_pose in BOARDS[board].slot_poses(cell.pose(board)).items():
            occupied = False
            for b in buttons:
                pose = cell.pose(b)
                err = seat_error(BUTTONS[b], pose, slot_pose)
                if b != held and err.within(SEATED_POSITION, SEATED_TILT):
                    atoms.add(Atom("is_button_in_slot", (b, slot)))
                    seated.add(b)
                if np.linalg.norm(pose[:3, 3] - BUTTONS[b].seated_pose(slot_pose)[:3, 3]) < SLOT_OCCUPIED_DISTANCE:
                    occupied = True
            if not occupied:
                atoms.add(Atom("is_slot_empty", (slot,)))
    for b in buttons:
        pose = cell.pose(b)
        upright = pose[2, 2] > np.cos(np.radians(10))
        if b != held and b not in seated and upright and abs(pose[2, 3] - BUTTONS[b].height / 2) < ON_TABLE_HEIGHT:
            atoms.add(Atom("is_on_table", (b,)))
    return frozenset(atoms)
