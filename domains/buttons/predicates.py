"""The buttons domain's predicates and vocabulary.

The thesis's four predicates cannot tell a button lying on the table from one that is simply not
anywhere the planner knows about: a "pick from the table" action learned from them has only
`is_gripper_empty` as its precondition and would happily be applied to a button sitting in a slot,
leaving it both grasped and in the slot. `is_on_table(Button)` is added for exactly that distinction,
and nothing else is added.
"""

from __future__ import annotations

from domains.atoms import Vocabulary
from domains.buttons.catalogue import BOARDS, BUTTONS, GRIPPER, TYPE_PARENTS, all_slots

PREDICATES: dict[str, tuple[str, ...]] = {
    "is_gripper_empty": ("Gripper",),
    "is_grasped": ("Button", "Gripper"),
    "is_button_in_slot": ("Button", "Slot"),
    "is_slot_empty": ("Slot",),
    "is_on_table": ("Button",),
}


def vocabulary(objects: list[str] | None = None) -> Vocabulary:
    """Vocabulary over the catalogue, or over the objects of one scene (plus the gripper and their slots)."""
    objs: dict[str, str] = {GRIPPER: "Gripper"}
    names = list(BOARDS) + list(BUTTONS) if objects is None else objects
    for name in names:
        if name in BUTTONS:
            objs[name] = BUTTONS[name].pddl_type
        elif name in BOARDS:
            objs[name] = "Board"
            for slot in BOARDS[name].slot_names:
                objs[slot] = "Slot"
    if objects is None:
        for slot in all_slots():
            objs[slot] = "Slot"
    return Vocabulary(dict(TYPE_PARENTS), dict(PREDICATES), objs)
