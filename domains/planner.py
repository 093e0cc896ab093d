"""Ordering learned actions toward a goal with unified-planning, and checking the plan before it runs.

pyperplan is the embedded default; it searches for the shortest plan and ignores action costs, so the
cost metric is removed before calling it and the result says so. `fast-downward-opt` (extra `[fd]`)
is cost-optimal. Every plan, whoever made it, is put in `canonical_order` and goes through
unified-planning's sequential plan validator.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

from unified_planning.engines import PlanGenerationResultStatus, ValidationResultStatus
from unified_planning.plans import SequentialPlan

from domains.atoms import Atom, Vocabulary
from domains.learn import ActionSchema
from domains.pddl import build_problem

PLANNERS: dict[str, dict] = {
    "pyperplan": {"engine": "pyperplan", "extra": "up-pyperplan (installed with teachcell)", "costs": False},
    "fast-downward-opt": {"engine": "fast-downward-opt", "extra": "teachcell[fd]", "costs": True},
}
CANONICAL_ORDER_BUDGET = 20_000  # states `canonical_order` may expand (a 6-step plan takes under 100)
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
        found = [(PlanStep(a.action.name, tuple(str(p) for p in a.actual_parameters)), a) for a in result.plan.actions]
        by_step = dict(found)
        steps = canonical_order(built.actions, initial, tuple(s for s, _ in found), goals)
        up_plan = SequentialPlan([by_step[s] for s in steps], built.env)
    seconds = time.perf_counter() - t0
    validated = True
    if up_plan is not None:
        with built.env.factory.PlanValidator(name="sequential_plan_validator") as validator:
            validated = validator.validate(built.problem, up_plan).status == ValidationResultStatus.VALID
    cost = sum(built.actions[s.action].cost for s in steps)
    return PlanResult("solved", steps, planner, seconds, validated, cost, note)


def canonical_order(
    schemas: dict[str, ActionSchema], initial: frozenset, steps: tuple[PlanStep, ...], goals: list[Atom]
) -> tuple[PlanStep, ...]:
    """The plan's steps in one order of its own, whatever order the planner returned them in.

    Among plans of the same length pyperplan returns whichever its search meets first, and its grounding
    walks Python sets, so that depends on the process's string hashing (PYTHONHASHSEED): `three` seed
    13 of bench/solve.py planned the safety button, then the arrow, then the red button in one process
    and safety, red, arrow in another, and only one of them succeeded. A robot that does different
    things on the same scene cannot be debugged or benchmarked. So the steps are put in the goals'
    order, the order a user writes them in: each step goes by the first goal naming one of its objects
    (then by its text), and of the orders of the planner's steps that run and reach the goals, the
    one smallest by that key position by position is taken (a search with dead ends remembered). It
    reorders the same steps, so its length and cost are the planner's."""
    ground = {s: schemas[s.action].ground(s.args) for s in set(steps)}

    def key(step: PlanStep) -> tuple[int, str]:
        named = set(step.args)
        return next((i for i, g in enumerate(goals) if named & set(g.args)), len(goals)), str(step)

    order = sorted(set(steps), key=key)
    dead: set = set()  # (state, steps left) from which no order of those steps reaches the goals
    budget = [CANONICAL_ORDER_BUDGET]

    def first_order(state: frozenset, left: Counter) -> list[PlanStep] | None:
        """The first order of the `left` steps from `state` that reaches the goals, trying the steps
        in key order at each position: so the smallest by key, position by position."""
        if not left:
            return [] if set(goals) <= state else None
        memo = (state, frozenset(left.items()))
        if memo in dead or budget[0] <= 0:
            return None
        budget[0] -= 1
        for step in order:
            pre, add, delete = ground[step]
            if left[step] and pre <= state:
                rest = first_order((state - delete) | add, left - Counter([step]))
                if rest is not None:
                    return [step, *rest]
        dead.add(memo)
        return None

    found = first_order(frozenset(initial), Counter(steps))
    # None only where the search ran out of budget or the planner's steps do not run as simulated
    # here; the validator then judges the planner's own order
    return steps if found is None else tuple(found)


def simulate(schemas: dict[str, ActionSchema], state: frozenset, steps) -> frozenset:
    """Apply plan steps symbolically (the state the plan expects after each step)."""
    for s in steps:
        pre, add, delete = schemas[s.action].ground(s.args)
        if not pre <= state:
            raise ValueError(f"{s}: preconditions {sorted(map(str, pre - state))} do not hold")
        state = (state - delete) | add
    return frozenset(state)
