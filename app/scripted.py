"""A pick-and-insert episode from simulator truth: the cell's own check that its physics can assemble.

This is the reference the taught, perception-driven loop is compared with: it sees true poses, so any
failure here is the simulation's or the hardware model's, never perception's.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.cell import Cell
from app.judge import SEATED_POSITION, SEATED_TILT
from domains import pose as P
from domains.buttons.catalogue import BUTTONS, slot_board
from domains.objects import SeatError, seat_error
from skills.scripted import insert, insertion_tcp, pick, top_down_tcp


@dataclass(frozen=True)
class EpisodeResult:
    button: str
    slot: str
    picked: bool
    seat: SeatError | None

    @property
    def inserted(self) -> bool:
        return self.seat is not None and self.seat.within(SEATED_POSITION, SEATED_TILT)


def pick_and_insert(cell: Cell, button: str, slot: str) -> EpisodeResult:
    """Grasp `button` from above with the fingers across the target board, insert it, judge it."""
    spec = BUTTONS[button]
    board_yaw = P.yaw(cell.pose(slot_board(slot).name))
    result = pick(cell.motion, cell.gripper, top_down_tcp(spec, cell.pose(button), board_yaw))
    if not result.ok:
        return EpisodeResult(button, slot, False, None)
    held = P.inverse(cell.pose(button)) @ cell.arm.tcp_pose()
    insert(cell.motion, cell.gripper, insertion_tcp(spec, cell.slot_pose(slot), held))
    cell.wait(1.0)
    return EpisodeResult(button, slot, True, seat_error(spec, cell.pose(button), cell.slot_pose(slot)))
