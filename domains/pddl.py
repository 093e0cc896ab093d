"""Learned actions and perceived states as unified-planning problems, and as PDDL text.

Every problem is built from scratch (its own fluents, actions and objects). They share unified-planning's
global environment only because version 1.3's grounder, which the plan validator uses, creates its
grounded actions there (`compilers/utils.py: create_action_with_given_subs` passes no environment), so a
problem in a private environment cannot be validated. What the global environment keeps between
problems is its type table, where a type is interned by name and parent and so cannot conflict here.
"""

from __future__ import annotations

from dataclasses import dataclass

import unified_planning.model as upm
from unified_planning.environment import Environment, get_environment
from unified_planning.io import PDDLWriter

from domains.atoms import Atom, Vocabulary
from domains.learn import ActionSchema

DOMAIN_NAME = "buttons"


def new_environment() -> Environment:
    env = get_environment()
    env.credits_stream = None  # engines print their credits otherwise
    return env


@dataclass
class BuiltProblem:
    """A unified-planning problem and the maps back from it to this project's names."""

    problem: upm.Problem
    env: Environment
    actions: dict[str, ActionSchema]
    fluents: dict[str, upm.Fluent]
    objects: dict[str, upm.Object]


def _param_name(kind: str, before: tuple[str, ...]) -> str:
    """Predicate parameters named by their type (`?button`), numbered only when a type repeats."""
    n = before.count(kind)
    return kind.lower() + (str(n + 1) if n else "")


def build_problem(
    schemas: list[ActionSchema],
    vocab: Vocabulary,
    initial: frozenset | None = None,
    goals: list[Atom] | None = None,
    name: str = "task",
    with_costs: bool = True,
) -> BuiltProblem:
    env = new_environment()
    tm = env.type_manager
    types: dict[str, upm.Type] = {}

    def utype(kind: str) -> upm.Type:
        if kind not in types:
            parent = vocab.type_parents.get(kind)
            types[kind] = tm.UserType(kind, utype(parent) if parent else None)
        return types[kind]

    for kind in vocab.type_parents:
        utype(kind)
    fluents = {
        p: upm.Fluent(
            p, tm.BoolType(), [upm.Parameter(_param_name(t, sig[:i]), utype(t), env) for i, t in enumerate(sig)], env
        )
        for p, sig in vocab.predicates.items()
    }
    problem = upm.Problem(name, env)
    for f in fluents.values():
        problem.add_fluent(f, default_initial_value=False)
    costs = {}
    for s in schemas:
        act = upm.InstantaneousAction(s.name, {v.lstrip("?"): utype(t) for v, t in s.parameters}, env)
        params = {v: act.parameter(v.lstrip("?")) for v, _ in s.parameters}

        def expr(atom: Atom, params=params):
            return fluents[atom.predicate](*(params[a] for a in atom.args))

        for a in s.preconditions:
            act.add_precondition(expr(a))
        for a in s.add:
            act.add_effect(expr(a), True)
        for a in s.delete:
            if a not in s.add:
                act.add_effect(expr(a), False)
        problem.add_action(act)
        costs[act] = env.expression_manager.Int(s.cost)
    objects = {n: upm.Object(n, utype(t), env) for n, t in vocab.objects.items()}
    problem.add_objects(objects.values())
    for atom in sorted(initial or (), key=str):
        problem.set_initial_value(fluents[atom.predicate](*(objects[a] for a in atom.args)), True)
    for atom in goals or ():
        problem.add_goal(fluents[atom.predicate](*(objects[a] for a in atom.args)))
    if with_costs and schemas:
        problem.add_quality_metric(upm.metrics.MinimizeActionCosts(costs, environment=env))
    return BuiltProblem(problem, env, {s.name: s for s in schemas}, fluents, objects)


def domain_pddl(schemas: list[ActionSchema], vocab: Vocabulary) -> str:
    """The domain as PDDL with action costs (the shipped `domains/buttons/domain.pddl`)."""
    no_objects = Vocabulary(vocab.type_parents, vocab.predicates, {})
    built = build_problem(schemas, no_objects, name="buttons_problem")
    built.problem.name = DOMAIN_NAME
    return _sorted_types(PDDLWriter(built.problem).get_domain())


def _sorted_types(text: str) -> str:
    """Sort the names on each `(:types` line: the writer emits sibling types in hash-set order, which
    changes between runs and would make the shipped domain file differ from a fresh `teach`."""
    out, in_types = [], False
    for line in text.splitlines():
        if line.strip().startswith("(:types"):
            in_types = True
        elif in_types and line.strip() == ")":
            in_types = False
        elif in_types and " - " in line:
            names, parent = line.strip().split(" - ")
            indent = line[: len(line) - len(line.lstrip())]
            line = f"{indent}{' '.join(sorted(names.split()))} - {parent}"
        out.append(line)
    return "\n".join(out) + ("\n" if text.endswith("\n") else "")


def problem_pddl(built: BuiltProblem) -> tuple[str, str]:
    """(domain, problem) PDDL of one problem, written together so their names agree: the writer
    renames an object that shares its type's name (`gripper`), in both files alike."""
    writer = PDDLWriter(built.problem)
    return writer.get_domain(), writer.get_problem()
