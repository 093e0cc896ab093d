"""The cell's objects: two modular boards and three buttons of a 22 mm push-button series.

Sizes follow a common 22 mm series (22 mm mounting hole, 28 mm bezel, 40 mm mushroom head). The
red and arrow buttons share one body and differ only by the design printed on their face, which is
what makes them hard for a camera and trivial for the gripper.
"""

from __future__ import annotations

from domains.objects import BoardSpec, ButtonSpec, Cylinder

HOLE_CLEARANCE = 0.0005  # radial, m: 23 mm hole for the 22 mm stem
HOLE_CHAMFER = 0.0015  # 45-degree lead-in, m
STEM = Cylinder(radius=0.011, length=0.014, z=0.0)

_small_parts = (
    Cylinder(0.011, 0.014, -0.016 + 0.007),
    Cylinder(0.014, 0.018, -0.016 + 0.014 + 0.009),
)
_safety_parts = (
    Cylinder(0.011, 0.014, -0.017 + 0.007),
    Cylinder(0.014, 0.006, -0.017 + 0.014 + 0.003),
    Cylinder(0.020, 0.014, -0.017 + 0.020 + 0.007),
)
_BODY = (0.18, 0.18, 0.2, 1.0)

RED_BUTTON = ButtonSpec("red_button", "SmallButton", _small_parts, 0.015, _BODY, "red", grasp_height=0.029)
ARROW_BUTTON = ButtonSpec("arrow_button", "SmallButton", _small_parts, 0.015, _BODY, "arrow", grasp_height=0.029)
SAFETY_BUTTON = ButtonSpec(
    "safety_button", "LargeButton", _safety_parts, 0.030, (0.9, 0.75, 0.1, 1.0), "safety", grasp_height=0.029
)

_BOARD_RGBA = (0.55, 0.58, 0.62, 1.0)
BOARD2 = BoardSpec(
    "board2", 2, (0.11, 0.06, 0.02), 0.05, STEM.radius + HOLE_CLEARANCE, 0.015, HOLE_CHAMFER, _BOARD_RGBA
)
BOARD3 = BoardSpec(
    "board3", 3, (0.16, 0.06, 0.02), 0.05, STEM.radius + HOLE_CLEARANCE, 0.015, HOLE_CHAMFER, _BOARD_RGBA
)

BUTTONS: dict[str, ButtonSpec] = {b.name: b for b in (RED_BUTTON, ARROW_BUTTON, SAFETY_BUTTON)}
BOARDS: dict[str, BoardSpec] = {b.name: b for b in (BOARD2, BOARD3)}
CATALOGUE: dict[str, ButtonSpec | BoardSpec] = {**BOARDS, **BUTTONS}
# Told apart only by the design on their face; where it cannot be read, either is only "a button".
LOOK_ALIKES = (RED_BUTTON.name, ARROW_BUTTON.name)
UNKNOWN_BUTTON = "unknown_button"

# Planning types: the most specific type of each constant is what demonstrations are lifted to.
TYPE_PARENTS: dict[str, str | None] = {
    "Gripper": None,
    "Button": None,
    "SmallButton": "Button",
    "LargeButton": "Button",
    "Slot": None,
    "Board": None,
}
GRIPPER = "gripper"


def slot_board(slot: str) -> BoardSpec:
    """The board a slot name belongs to (`board3_slot2` -> board3)."""
    board = slot.split("_slot")[0]
    if board not in BOARDS or slot not in BOARDS[board].slot_names:
        known = [s for b in BOARDS.values() for s in b.slot_names]
        raise KeyError(f"unknown slot {slot!r}; known slots: {', '.join(known)}")
    return BOARDS[board]


def seen_as(name: str) -> str:
    """The catalogue object a name is perceived as: a slot is seen through its board, anything else
    is itself (`board3_slot2` -> board3, `red_button` -> red_button)."""
    return slot_board(name).name if "_slot" in name else name


def all_slots() -> list[str]:
    return [s for b in BOARDS.values() for s in b.slot_names]
