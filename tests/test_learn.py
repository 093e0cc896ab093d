"""Demonstration -> action: the state diff yields exactly the thesis's actions, lifted and merged."""

from __future__ import annotations

import numpy as np
import pytest

from domains.buttons.predicates import vocabulary
from domains.learn import LearningError, Move, learn_action, merge
from tests.problems import state, thesis_actions


def test_pick_is_the_thesis_pick_plus_on_table():
    pick = thesis_actions()["pick_small"].schema
    assert dict(pick.parameters) == {"?smallbutton": "SmallButton", "?gripper": "Gripper"}
    assert {str(a) for a in pick.preconditions} == {"is_gripper_empty(?gripper)", "is_on_table(?smallbutton)"}
    assert {str(a) for a in pick.add} == {"is_grasped(?smallbutton, ?gripper)"}
    assert {str(a) for a in pick.delete} == {"is_gripper_empty(?gripper)", "is_on_table(?smallbutton)"}
    assert pick.cost == 50


def test_insert_is_the_thesis_insert():
    ins = thesis_actions()["insert_small"].schema
    assert dict(ins.parameters) == {"?smallbutton": "SmallButton", "?slot": "Slot", "?gripper": "Gripper"}
    assert {str(a) for a in ins.preconditions} == {"is_grasped(?smallbutton, ?gripper)", "is_slot_empty(?slot)"}
    assert {str(a) for a in ins.add} == {"is_gripper_empty(?gripper)", "is_button_in_slot(?smallbutton, ?slot)"}
    assert {str(a) for a in ins.delete} == {"is_grasped(?smallbutton, ?gripper)", "is_slot_empty(?slot)"}


def test_unrelated_atoms_are_not_preconditions():
    pick = thesis_actions()["pick_small"].schema
    assert not any(a.predicate == "is_slot_empty" for a in pick.preconditions)


def test_demos_with_the_same_schema_merge_and_types_keep_them_apart():
    v = vocabulary()
    red = learn_action(
        "pick_small",
        state("is_gripper_empty(gripper)", "is_on_table(red_button)"),
        state("is_grasped(red_button, gripper)"),
        [],
        v,
    )
    arrow = learn_action(
        "grab_arrow",
        state("is_gripper_empty(gripper)", "is_on_table(arrow_button)"),
        state("is_grasped(arrow_button, gripper)"),
        [],
        v,
    )
    large = learn_action(
        "pick_small",
        state("is_gripper_empty(gripper)", "is_on_table(safety_button)"),
        state("is_grasped(safety_button, gripper)"),
        [],
        v,
    )
    merged = merge([red, arrow, large])
    assert [m.schema.name for m in merged] == ["pick_small", "pick_small_2"]
    assert merged[0].demos == 2
    assert dict(merged[1].schema.parameters)["?largebutton"] == "LargeButton"


def test_moves_are_lifted_to_parameters():
    v = vocabulary()
    act = learn_action(
        "pick_small",
        state("is_gripper_empty(gripper)", "is_on_table(red_button)"),
        state("is_grasped(red_button, gripper)"),
        [("red_button", Move("red_button", np.eye(4)))],
        v,
    )
    assert act.steps[0].ref == "?smallbutton"


def test_a_move_relative_to_an_unrelated_object_is_refused():
    v = vocabulary()
    with pytest.raises(LearningError, match="relative to 'board2'.*use one of: red_button, gripper, world"):
        learn_action(
            "pick_small",
            state("is_gripper_empty(gripper)", "is_on_table(red_button)"),
            state("is_grasped(red_button, gripper)"),
            [("board2", Move("board2", np.eye(4)))],
            v,
        )


def test_a_demo_that_changes_nothing_is_refused():
    s = state("is_gripper_empty(gripper)")
    with pytest.raises(LearningError, match="changed nothing"):
        learn_action("wave", s, s, [], vocabulary())


def test_shipped_demos_reproduce_the_thesis_example_actions():
    """Written from the thesis, not from the shipped file: pick (gripper, small button; pre
    is_gripper_empty; eff is_grasped, not is_gripper_empty; +50) and insert (button, gripper, slot;
    pre is_grasped, is_slot_empty; eff is_gripper_empty, is_button_in_slot, not is_grasped, not
    is_slot_empty; +50). The one documented addition is is_on_table on the pick."""
    from domains import library

    actions = {a.schema.name: a.schema for a in library.load()}
    pick, insert = actions["pick_small"], actions["insert_small"]

    def kinds(schema):
        return sorted(t for _, t in schema.parameters)

    def preds(atoms):
        return sorted(a.predicate for a in atoms)

    assert kinds(pick) == ["Gripper", "SmallButton"] and pick.cost == 50
    assert preds(pick.preconditions) == ["is_gripper_empty", "is_on_table"]
    assert preds(pick.add) == ["is_grasped"] and preds(pick.delete) == ["is_gripper_empty", "is_on_table"]
    assert kinds(insert) == ["Gripper", "Slot", "SmallButton"] and insert.cost == 50
    assert preds(insert.preconditions) == ["is_grasped", "is_slot_empty"]
    assert preds(insert.add) == ["is_button_in_slot", "is_gripper_empty"]
    assert preds(insert.delete) == ["is_grasped", "is_slot_empty"]


def test_shipped_domain_stays_plain_typed_strips():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "domains/buttons/domain.pddl").read_text()
    assert "(:requirements :strips :typing :action-costs)" in text
    for feature in ("(=", ":equality", ":numeric-fluents", ":negative-preconditions", "(or ", "forall", "when"):
        assert feature not in text
    assert text.count("(increase (total-cost)") == 5
