"""Goal strings: good ones parse, bad ones are refused in one line that lists what is known."""

from __future__ import annotations

import pytest

from domains.atoms import Atom, VocabularyError
from domains.buttons.predicates import vocabulary


def test_goal_parses():
    v = vocabulary()
    assert v.parse("is_button_in_slot(red_button, board3_slot2)") == Atom(
        "is_button_in_slot", ("red_button", "board3_slot2")
    )
    assert v.parse("  is_gripper_empty( gripper ) ") == Atom("is_gripper_empty", ("gripper",))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "is_button_in_hole(red_button, board3_slot2)",
            "unknown predicate 'is_button_in_hole'.*known predicates: is_gripper_empty",
        ),
        ("is_button_in_slot(green_button, board3_slot2)", "unknown object 'green_button'.*known objects: gripper"),
        (
            "is_button_in_slot(board3_slot2, red_button)",
            "board3_slot2 is a Slot, but is_button_in_slot needs a Button.*valid: red_button",
        ),
        ("is_slot_empty(board3_slot2, board2_slot1)", "takes \\(Slot\\)"),
        ("is_button_in_slot red_button", "malformed goal"),
        ("is_slot_empty(board3 slot2)", "malformed argument list"),
    ],
)
def test_bad_goals_are_refused_with_what_is_known(text, message):
    with pytest.raises(VocabularyError, match=message) as info:
        vocabulary().parse(text)
    assert "\n" not in str(info.value)


def test_scene_vocabulary_only_knows_the_scene_objects():
    v = vocabulary(["board2", "red_button"])
    assert set(v.objects) == {"gripper", "board2", "board2_slot1", "board2_slot2", "red_button"}
    with pytest.raises(VocabularyError, match="unknown object 'board3_slot1'"):
        v.parse("is_slot_empty(board3_slot1)")
