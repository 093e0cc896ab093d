"""A shared library of small planning problems with a known-valid plan each.

The action schemas are learned here from hand-written before/after states (no simulator), exactly as
teaching learns them from perceived ones, so planner and tree tests share one source of truth.
"""

from __future__ import annotations

from dataclasses import dataclass

from domains.atoms import Atom
from domains.buttons.catalogue import all_slots
from domains.buttons.predicates import vocabulary
from domains.learn import GripperCommand, LearnedAction, Move, learn_action

G = "gripper"


def A(text: str) -> Atom:
    return vocabulary().parse(text)


def state(*texts: str) -> frozenset:
    return frozenset(A(t) for t in texts)


def empty_slots(*except_: str) -> list[str]:
    return [f"is_slot_empty({s})" for s in all_slots() if s not in except_]


def _moves(ref: str, command: str = "close") -> list:
    import numpy as np

    return [(ref, Move(ref, np.eye(4), "joint")), ("world", GripperCommand(command))]


def thesis_actions() -> dict[str, LearnedAction]:
    """pick_small, pick_large, insert_small, insert_large, take_out_small, from state diffs."""
    v = vocabulary()
    table = ("is_on_table(red_button)", "is_on_table(arrow_button)", "is_on_table(safety_button)")
    acts = [
        learn_action(
            "pick_small",
            state("is_gripper_empty(gripper)", *table, *empty_slots()),
            state("is_grasped(red_button, gripper)", *table[1:], *empty_slots()),
            _moves("red_button"),
            v,
        ),
        learn_action(
            "insert_small",
            state("is_grasped(red_button, gripper)", *empty_slots()),
            state(
                "is_gripper_empty(gripper)", "is_button_in_slot(red_button, board3_slot2)", *empty_slots("board3_slot2")
            ),
            _moves("board3_slot2", "open"),
            v,
        ),
        learn_action(
            "pick_large",
            state("is_gripper_empty(gripper)", "is_on_table(safety_button)"),
            state("is_grasped(safety_button, gripper)"),
            _moves("safety_button"),
            v,
        ),
        learn_action(
            "insert_large",
            state("is_grasped(safety_button, gripper)", "is_slot_empty(board2_slot1)"),
            state("is_gripper_empty(gripper)", "is_button_in_slot(safety_button, board2_slot1)"),
            _moves("board2_slot1", "open"),
            v,
        ),
        learn_action(
            "take_out_small",
            state("is_gripper_empty(gripper)", "is_button_in_slot(arrow_button, board3_slot1)"),
            state("is_grasped(arrow_button, gripper)", "is_slot_empty(board3_slot1)"),
            _moves("board3_slot1"),
            v,
        ),
    ]
    return {a.schema.name: a for a in acts}


@dataclass(frozen=True)
class Problem:
    name: str
    initial: frozenset
    goals: tuple[Atom, ...]
    valid_plan: tuple[str, ...]  # a known-valid plan, as "action(arg, ...)"
    solvable: bool = True


ON_TABLE = ("is_on_table(red_button)", "is_on_table(arrow_button)", "is_on_table(safety_button)")
PROBLEMS = [
    Problem(
        "one insertion",
        state("is_gripper_empty(gripper)", *ON_TABLE, *empty_slots()),
        (A("is_button_in_slot(red_button, board3_slot2)"),),
        ("pick_small(red_button, gripper)", "insert_small(red_button, board3_slot2, gripper)"),
    ),
    Problem(
        "three buttons",
        state("is_gripper_empty(gripper)", *ON_TABLE, *empty_slots()),
        (
            A("is_button_in_slot(red_button, board3_slot1)"),
            A("is_button_in_slot(arrow_button, board3_slot3)"),
            A("is_button_in_slot(safety_button, board2_slot2)"),
        ),
        (
            "pick_small(red_button, gripper)",
            "insert_small(red_button, board3_slot1, gripper)",
            "pick_small(arrow_button, gripper)",
            "insert_small(arrow_button, board3_slot3, gripper)",
            "pick_large(safety_button, gripper)",
            "insert_large(safety_button, board2_slot2, gripper)",
        ),
    ),
    Problem(
        "slot to slot",
        state(
            "is_gripper_empty(gripper)", "is_button_in_slot(arrow_button, board3_slot1)", *empty_slots("board3_slot1")
        ),
        (A("is_button_in_slot(arrow_button, board2_slot2)"),),
        ("take_out_small(arrow_button, gripper, board3_slot1)", "insert_small(arrow_button, board2_slot2, gripper)"),
    ),
    Problem(
        "already true",
        state("is_gripper_empty(gripper)", "is_button_in_slot(red_button, board2_slot1)"),
        (A("is_button_in_slot(red_button, board2_slot1)"),),
        (),
    ),
    Problem(
        "unsolvable: no skill takes a large button out",
        state(
            "is_gripper_empty(gripper)", "is_button_in_slot(safety_button, board2_slot1)", *empty_slots("board2_slot1")
        ),
        (A("is_button_in_slot(safety_button, board3_slot2)"),),
        (),
        solvable=False,
    ),
]
