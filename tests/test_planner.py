"""Planning over the shared problem library: valid plans, the empty plan, unsolvable goals, PDDL I/O."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from unified_planning.io import PDDLReader

from domains.buttons.predicates import vocabulary
from domains.pddl import build_problem, domain_pddl, problem_pddl
from domains.planner import COST_NOTE, PLANNERS, PlannerError, PlanStep, canonical_order, plan, simulate
from tests.problems import PROBLEMS, A, empty_slots, state, thesis_actions

ACTIONS = thesis_actions()
SCHEMAS = [a.schema for a in ACTIONS.values()]


@pytest.mark.parametrize("planner", list(PLANNERS))
@pytest.mark.parametrize("problem", PROBLEMS, ids=[p.name for p in PROBLEMS])
def test_planner_on_problem_library(problem, planner):
    result = plan(SCHEMAS, vocabulary(), problem.initial, list(problem.goals), planner)
    if not problem.solvable:
        assert result.status == "unsolvable" and not result.steps
        return
    assert result.solved and result.validated
    assert len(result.steps) == len(problem.valid_plan)
    end = simulate({s.name: s for s in SCHEMAS}, problem.initial, result.steps)
    assert set(problem.goals) <= end
    assert result.cost == 50 * len(problem.valid_plan)
    # the library's known-valid plan reaches the goal too (the planner may order independent steps otherwise)
    steps = [
        PlanStep(t.split("(")[0], tuple(x.strip() for x in t[t.index("(") + 1 : -1].split(",")))
        for t in problem.valid_plan
    ]
    assert set(problem.goals) <= simulate({s.name: s for s in SCHEMAS}, problem.initial, steps)


def test_pyperplan_says_it_ignores_costs():
    p = PROBLEMS[0]
    assert plan(SCHEMAS, vocabulary(), p.initial, list(p.goals), "pyperplan").note == COST_NOTE
    assert plan(SCHEMAS, vocabulary(), p.initial, list(p.goals), "fast-downward-opt").note == ""


def test_unknown_planner_lists_the_known_ones():
    with pytest.raises(PlannerError, match="unknown planner 'lama'; available: pyperplan, fast-downward-opt"):
        plan(SCHEMAS, vocabulary(), PROBLEMS[0].initial, list(PROBLEMS[0].goals), "lama")


def test_written_pddl_parses_back(tmp_path):
    (tmp_path / "domain_only.pddl").write_text(domain_pddl(SCHEMAS, vocabulary()))
    domain = PDDLReader().parse_problem(str(tmp_path / "domain_only.pddl"))
    assert {a.name for a in domain.actions} == set(ACTIONS)
    p = PROBLEMS[1]
    built = build_problem(SCHEMAS, vocabulary(), p.initial, list(p.goals))
    domain_text, problem_text = problem_pddl(built)
    (tmp_path / "domain.pddl").write_text(domain_text)
    (tmp_path / "problem.pddl").write_text(problem_text)
    parsed = PDDLReader().parse_problem(str(tmp_path / "domain.pddl"), str(tmp_path / "problem.pddl"))
    assert {a.name for a in parsed.actions} == set(ACTIONS)
    goal_text = str(parsed.goals[0])
    assert all(f"{g.predicate}({', '.join(g.args)})" in goal_text for g in p.goals)
    assert len(parsed.initial_values) > 0 and len(parsed.all_objects) == len(vocabulary().objects)
    assert {f.name for f in parsed.fluents} >= {"is_gripper_empty", "is_grasped", "is_button_in_slot", "is_slot_empty"}


THREE = [
    "is_button_in_slot(red_button, board2_slot2)",
    "is_button_in_slot(arrow_button, board3_slot1)",
    "is_button_in_slot(safety_button, board3_slot2)",
]
ON_TABLE = state(
    "is_gripper_empty(gripper)",
    "is_on_table(red_button)",
    "is_on_table(arrow_button)",
    "is_on_table(safety_button)",
    *empty_slots(),
)


def test_equal_plans_come_in_the_goals_order():
    """Three buttons can go in six orders of the same length; the plan takes the one the goals are
    written in, and written the other way round, the other way round."""
    goals = [A(g) for g in THREE]
    for written in (goals, goals[::-1]):
        steps = plan(SCHEMAS, vocabulary(), ON_TABLE, written).steps
        moved = [s.args[0] for s in steps if s.action.startswith("insert_")]
        assert moved == [g.args[0] for g in written]


def test_canonical_order_keeps_what_the_plan_needs_first():
    """A goal written first that needs a later goal's button out of its slot waits for it: the order
    is the goals' only where the steps allow."""
    initial = state(
        "is_gripper_empty(gripper)",
        "is_on_table(red_button)",
        "is_button_in_slot(arrow_button, board3_slot1)",
        *empty_slots("board3_slot1"),
    )
    goals = [A("is_button_in_slot(red_button, board3_slot1)"), A("is_button_in_slot(arrow_button, board2_slot2)")]
    steps = plan(SCHEMAS, vocabulary(), initial, goals).steps
    assert [s.action for s in steps] == ["take_out_small", "insert_small", "pick_small", "insert_small"]
    assert steps[1].args[1] != "board3_slot1" and set(goals) <= simulate({s.name: s for s in SCHEMAS}, initial, steps)
    shuffled = (steps[2], steps[3], steps[0], steps[1])  # the red button first: an order that cannot run
    assert canonical_order({s.name: s for s in SCHEMAS}, initial, shuffled, goals) == steps


def test_the_plan_is_the_same_whatever_the_string_hashing():
    """pyperplan's grounding walks sets of strings, so the plan it meets first among equal ones hung
    on PYTHONHASHSEED; under hash seeds 0 and 4 it returned two orders of `three` seed 13's plan."""
    script = (
        "from domains.buttons.predicates import vocabulary\n"
        "from domains.planner import plan\n"
        "from tests.problems import A, thesis_actions\n"
        "from tests.test_planner import ON_TABLE, THREE\n"
        "schemas = [a.schema for a in thesis_actions().values()]\n"
        "print([str(s) for s in plan(schemas, vocabulary(), ON_TABLE, [A(g) for g in THREE]).steps])\n"
    )
    root = Path(__file__).resolve().parents[1]
    out = {
        seed: subprocess.run(
            [sys.executable, "-c", script],
            cwd=root,
            env={**os.environ, "PYTHONHASHSEED": seed},
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for seed in ("0", "4")
    }
    assert out["0"] == out["4"] and "pick_small(red_button, gripper)" in out["0"]
