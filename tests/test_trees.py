"""Behaviour trees ticked against a scripted executor, with every node's expected status written down."""

from __future__ import annotations

from py_trees.common import Status

from domains.planner import PlanStep, simulate
from skills.trees import action_subtree, ascii_tree, plan_tree, render_png, setup_tree, tick_to_end
from tests.problems import PROBLEMS, thesis_actions

ACTIONS = thesis_actions()
SCHEMAS = {n: a.schema for n, a in ACTIONS.items()}


class ScriptedExecutor:
    """A symbolic cell: each action's effects appear when its last step runs, unless told to fail."""

    def __init__(self, state, fail_move: int | None = None, miss_grasp: bool = False, no_effect: bool = False):
        self.state = frozenset(state)
        self.fail_move, self.miss_grasp, self.no_effect = fail_move, miss_grasp, no_effect
        self.moves = 0
        self.perceptions = 0
        self.pending = None

    def perceive(self, action=0):
        self.perceptions += 1
        return self.state

    def move(self, step, bindings, label, action=0):
        self.moves += 1
        if self.fail_move == self.moves:
            return f"{label}: unreachable"
        return None

    def gripper(self, command, expect, action=0):
        if command == "close" and self.miss_grasp:
            return "grasp missed"
        if self.pending and not self.no_effect:
            self.state = simulate(SCHEMAS, self.state, [self.pending])
        return None


def run(step: PlanStep, executor: ScriptedExecutor):
    root = action_subtree(ACTIONS[step.action], step.args)
    executor.pending = step
    log: list = []
    setup_tree(root, executor, log)
    return root, tick_to_end(root), log


def statuses(root):
    return {n.name: n.status for n in root.iterate()}


PICK = PlanStep("pick_small", ("red_button", "gripper"))
INITIAL = PROBLEMS[0].initial


def test_action_subtree_success_statuses():
    root, status, log = run(PICK, ScriptedExecutor(INITIAL))
    s = statuses(root)
    assert status == Status.SUCCESS
    assert s["1. done already? pick_small(red_button, gripper)"] == Status.FAILURE
    assert s["1.0 pre: pick_small(red_button, gripper)"] == Status.SUCCESS
    assert s["1.1 joint move rel. red_button"] == Status.SUCCESS
    assert s["1.2 close gripper"] == Status.SUCCESS
    assert s["1.3 effects: pick_small(red_button, gripper)"] == Status.SUCCESS
    assert [e["status"] for e in log] == ["SUCCESS"] * 4


def test_effects_already_true_skip_the_action():
    done = simulate(SCHEMAS, INITIAL, [PICK])
    ex = ScriptedExecutor(done)
    root, status, _ = run(PICK, ex)
    s = statuses(root)
    assert status == Status.SUCCESS and ex.moves == 0
    assert s["1. done already? pick_small(red_button, gripper)"] == Status.SUCCESS
    assert s["1.0 pre: pick_small(red_button, gripper)"] == Status.INVALID  # never ticked


def test_failed_precondition_fails_before_moving():
    ex = ScriptedExecutor(PROBLEMS[2].initial)  # the red button is not on the table there
    root, status, log = run(PICK, ex)
    assert status == Status.FAILURE and ex.moves == 0
    assert statuses(root)["1.0 pre: pick_small(red_button, gripper)"] == Status.FAILURE
    assert "missing is_on_table(red_button)" in log[-1]["detail"]


def test_unreachable_move_fails_the_action():
    ex = ScriptedExecutor(INITIAL, fail_move=1)
    root, status, _ = run(PICK, ex)
    s = statuses(root)
    assert status == Status.FAILURE
    assert s["1.1 joint move rel. red_button"] == Status.FAILURE
    assert s["1.2 close gripper"] == Status.INVALID


def test_missed_grasp_fails_the_action():
    root, status, log = run(PICK, ScriptedExecutor(INITIAL, miss_grasp=True))
    assert status == Status.FAILURE
    assert statuses(root)["1.2 close gripper"] == Status.FAILURE
    assert log[-1]["detail"] == "grasp missed"


def test_effects_that_did_not_happen_fail_the_action():
    root, status, log = run(PICK, ScriptedExecutor(INITIAL, no_effect=True))
    assert status == Status.FAILURE
    assert statuses(root)["1.3 effects: pick_small(red_button, gripper)"] == Status.FAILURE
    assert "missing is_grasped(red_button, gripper)" in log[-1]["detail"]


def test_plan_tree_runs_every_action_in_order(tmp_path):
    steps = [
        PlanStep("pick_small", ("red_button", "gripper")),
        PlanStep("insert_small", ("red_button", "board3_slot2", "gripper")),
    ]

    class PlanExecutor(ScriptedExecutor):
        def gripper(self, command, expect, action=0):
            self.state = simulate(SCHEMAS, self.state, [steps[0] if command == "close" else steps[1]])
            return None

    ex = PlanExecutor(INITIAL)
    root = plan_tree(ACTIONS, steps)
    setup_tree(root, ex, [])
    assert tick_to_end(root) == Status.SUCCESS
    assert "2. insert_small(red_button, board3_slot2, gripper)" in ascii_tree(root)
    png = render_png(root, tmp_path / "tree.png")
    assert png is not None and (tmp_path / "tree.png").stat().st_size > 1000


def test_empty_plan_succeeds():
    root = plan_tree(ACTIONS, [])
    setup_tree(root, ScriptedExecutor(INITIAL), [])
    assert tick_to_end(root) == Status.SUCCESS
