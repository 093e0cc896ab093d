"""Ordering learned actions toward a goal with unified-planning, and checking the plan before it runs.

pyperplan is the embedded default; it searches for the shortest plan and ignores action costs, so the
cost metric is removed before calling it and the result says so. `fast-downward-opt` (extra `[fd]`)
is cost-optimal. Every plan, whoever made it, goes through unified-planning's sequential plan validator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from unified_planning.engines import PlanGenerationResultStatus, ValidationResultStatus

from domains.atoms import Atom, Vocabulary
from domains.learn import ActionSchema
from domains.pddl import build_problem

PLANNERS: dict[str, dict] = {
    "pyperplan": {"engine": "pyperplan", "extra": "up-pyperplan (installed with teachcell)", "costs": False},
    "fast-downward-opt": {"engine": "fast-downward-opt", "extra": "teachcell[fd]", "costs": True},
}
COST_NOTE = "pyperplan ignores action costs: the plan found is the shortest, not the cheapest"


class PlannerError(RuntimeError):
    """The planner could not be run at all (unknown name, missing extra)."""


@dataclass(frozen=True)
class PlanStep:
    action: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"{self.action}({', '.join(self.args)})"


@dataclass(frozen=True)
class PlanResult:
    status: str  # "solved" or "unsolvable"
    steps: tuple[PlanStep, ...]
    planner: str
    seconds: float
    validated: bool
    cost: int
    note: str = ""

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def plan(
    schemas: list[ActionSchema],
    vocab: Vocabulary,
    initial: frozenset,
    goals: list[Atom],
    planner: str = "pyperplan",
) -> PlanResult:
    if planner not in PLANNERS:
        raise PlannerError(f"unknown planner {planner!r}; available: {', '.join(PLANNERS)}")
    info = PLANNERS[planner]
    built = build_problem(schemas, vocab, initial, goals, with_costs=info["costs"])
    note = "" if info["costs"] else COST_NOTE
    t0 = time.perf_counter()
    if set(goals) <= set(initial):
        steps: tuple[PlanStep, ...] = ()
        up_plan = None
    else:
        try:
            engine = built.env.factory.OneshotPlanner(name=info["engine"])
        except Exception as exc:  # the engine's package is missing: say which extra provides it
            raise PlannerError(f"planner {planner!r} is not available ({exc}); install {info['extra']}") from None
        with engine:
            result = engine.solve(built.problem)
        if result.status not in (
            PlanGenerationResultStatus.SOLVED_SATISFICING,
            PlanGenerationResultStatus.SOLVED_OPTIMALLY,
        ):
            return PlanResult("unsolvable", (), planner, time.perf_counter() - t0, False, 0, note)
        up_plan = result.plan
        steps = tuple(PlanStep(a.action.name, tuple(str(p) for p in a.actual_parameters)) for a in up_plan.actions)
    seconds = time.perf_counter() - t0
    validated = True
    if up_plan is not None:
        with built.env.factory.PlanValidator(name="sequential_plan_validator") as validator:
            validated = validator.validate(built.problem, up_plan).status == ValidationResultStatus.VALID
    cost = sum(built.actions[s.action].cost for s in steps)
    return PlanResult("solved", steps, planner, seconds, validated, cost, note)


def simulate(schemas: dict[str, ActionSchema], state: frozenset, steps) -> frozenset:
    """Apply plan steps symbolically (the state the plan expects after each step)."""
    for s in steps:
        pre, add, delete = schemas[s.action].ground(s.args)
        if not pre <= state:
            raise ValueError(f"{s}: preconditions {sorted(map(str, pre - state))} do not hold")
        state = (state - delete) | add
    return frozenset(state)
