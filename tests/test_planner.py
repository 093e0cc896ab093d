"""Planning over the shared problem library: valid plans, the empty plan, unsolvable goals, PDDL I/O."""

from __future__ import annotations

import pytest
from unified_planning.io import PDDLReader

from domains.buttons.predicates import vocabulary
from domains.pddl import build_problem, domain_pddl, problem_pddl
from domains.planner import COST_NOTE, PLANNERS, PlannerError, PlanStep, plan, simulate
from tests.problems import PROBLEMS, thesis_actions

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
