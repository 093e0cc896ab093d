"""Hand-written pick and insert: the reference skills that taught skills are measured against.

They take poses, not a cell, so the same code runs wherever the poses come from (simulator truth in
the cell's own tests, perception elsewhere). Both are guarded: a grasp that closes on nothing and an
insertion that stops above its seat come back as results saying so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from domains import pose as P
from domains.objects import ButtonSpec
from skills.gripper import GraspResult, Gripper
from skills.motion import Motion, MoveResult

APPROACH = 0.06  # m above the grasp or insertion pose where the straight-line part begins
DOWN = P.rot_x(np.pi)  # tcp z pointing at the table


def top_down_tcp(button: ButtonSpec, button_pose: np.ndarray, yaw: float) -> np.ndarray:
    """Tool pose that grasps an upright button's head from above, fingers closing across `yaw`."""
    centre = button_pose[:3, 3] + button_pose[:3, 2] * (button.grasp_height - button.height / 2)
    return P.make(centre, P.rot_z(yaw) @ DOWN)


def insertion_tcp(button: ButtonSpec, slot_pose: np.ndarray, tcp_in_button: np.ndarray) -> np.ndarray:
    """Tool pose that puts the held button in its seated pose, for the grasp it is actually held in."""
    return button.seated_pose(slot_pose) @ tcp_in_button


@dataclass(frozen=True)
class PickResult:
    grasp: GraspResult
    moves: tuple[MoveResult, ...]

    @property
    def ok(self) -> bool:
        return not self.grasp.missed


def pick(motion: Motion, gripper: Gripper, grasp_tcp: np.ndarray, approach: float = APPROACH) -> PickResult:
    above = P.make((0, 0, approach)) @ grasp_tcp
    moves = [motion.move_to(above, "pre-grasp"), motion.move_linear(grasp_tcp, "grasp")]
    grasp = gripper.close()
    moves.append(motion.move_linear(above, "lift"))
    return PickResult(grasp, tuple(moves))


def insert(
    motion: Motion, gripper: Gripper, insert_tcp: np.ndarray, approach: float = APPROACH, speed: float = 0.03
) -> tuple[MoveResult, ...]:
    """Approach above the slot, descend along its axis, release, retreat."""
    above = P.make((0, 0, approach)) @ insert_tcp
    moves = [motion.move_to(above, "pre-insert"), motion.move_linear(insert_tcp, "insert", speed=speed)]
    gripper.open()
    moves.append(motion.move_linear(above, "retreat"))
    return tuple(moves)
