"""Demonstration -> typed PDDL action: the diff of the symbolic states before and after.

Effects are the atoms added and deleted; parameters are the objects those atoms name; preconditions
are the before-state atoms over exactly those parameters. Object names are lifted to variables of the
object's most specific type, and the taught motion is lifted with them: each move is stored relative to
a parameter (or to the world), so the same skill re-targets onto any object of that type. Two demos
that yield the same schema are one action.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from domains.atoms import Atom, Vocabulary

DEFAULT_COST = 50
WORLD = "world"


@dataclass(frozen=True)
class Move:
    """Go to the tool pose `relative` in the frame of `ref` (a parameter variable, or `world`).

    `mode` is "joint" (free-space, jerk-limited joint trajectory) or "linear" (straight-line tool path);
    `world_yaw` is the tool's heading when taught, used to pick among equivalent grasps of a
    rotationally symmetric reference.
    """

    ref: str
    relative: np.ndarray = field(compare=False)
    mode: str = "joint"
    world_yaw: float = 0.0


@dataclass(frozen=True)
class GripperCommand:
    command: str  # "open" or "close"


Step = Move | GripperCommand


@dataclass(frozen=True)
class ActionSchema:
    """A lifted action: typed parameters, positive preconditions, add and delete effects, a cost."""

    name: str
    parameters: tuple[tuple[str, str], ...]  # (variable, type), variables start with '?'
    preconditions: tuple[Atom, ...]
    add: tuple[Atom, ...]
    delete: tuple[Atom, ...]
    cost: int = DEFAULT_COST

    @property
    def key(self) -> tuple:
        """What makes two schemas the same action, whatever they are called."""
        return (self.parameters, self.preconditions, self.add, self.delete)

    def ground(self, args: tuple[str, ...]) -> tuple[frozenset, frozenset, frozenset]:
        """(preconditions, add, delete) with the parameters bound to `args`."""
        bind = {v: a for (v, _), a in zip(self.parameters, args, strict=True)}

        def sub(atoms):
            return frozenset(Atom(a.predicate, tuple(bind[x] for x in a.args)) for a in atoms)

        return sub(self.preconditions), sub(self.add), sub(self.delete)

    def bindings(self, args: tuple[str, ...]) -> dict[str, str]:
        return {v: a for (v, _), a in zip(self.parameters, args, strict=True)}


@dataclass(frozen=True)
class LearnedAction:
    schema: ActionSchema
    steps: tuple[Step, ...]
    demos: int = 1


class LearningError(ValueError):
    """A demonstration that cannot become an action; the message says which and why."""


def _var_name(kind: str, taken: set[str]) -> str:
    base = "?" + kind.lower()
    name, i = base, 2
    while name in taken:
        name, i = f"{base}{i}", i + 1
    return name


def learn_action(
    name: str,
    before: frozenset,
    after: frozenset,
    steps: list[tuple[str, object]],
    vocab: Vocabulary,
    cost: int = DEFAULT_COST,
) -> LearnedAction:
    """Lift one demonstrated action.

    `steps` are (ref object or "world", Move-or-GripperCommand) pairs, with Move.ref still a constant.
    """
    add = sorted(after - before)
    delete = sorted(before - after)
    if not add and not delete:
        raise LearningError(f"demo action {name!r} changed nothing in the symbolic state; nothing to learn")
    objects: list[str] = []
    for atom in (*add, *delete):
        for arg in atom.args:
            if arg not in objects:
                objects.append(arg)
    variables: dict[str, str] = {}
    params = []
    for obj in objects:
        kind = vocab.objects.get(obj)
        if kind is None:
            raise LearningError(f"demo action {name!r}: {obj!r} is not in the vocabulary")
        var = _var_name(kind, set(variables.values()))
        variables[obj] = var
        params.append((var, kind))
    pre = sorted(a for a in before if all(x in variables for x in a.args))

    def lift(atoms):
        return tuple(Atom(a.predicate, tuple(variables[x] for x in a.args)) for a in atoms)

    lifted_steps: list[Step] = []
    for i, (ref, step) in enumerate(steps, start=1):
        if isinstance(step, Move):
            if ref != WORLD and ref not in variables:
                raise LearningError(
                    f"demo action {name!r}, step {i}: the move is taught relative to {ref!r}, which the action's "
                    f"effects do not name; use one of: {', '.join([*variables, WORLD])}"
                )
            lifted_steps.append(
                Move(WORLD if ref == WORLD else variables[ref], step.relative, step.mode, step.world_yaw)
            )
        else:
            lifted_steps.append(step)
    schema = ActionSchema(name, tuple(params), lift(pre), lift(add), lift(delete), cost)
    return LearnedAction(schema, tuple(lifted_steps))


def merge(actions: list[LearnedAction]) -> list[LearnedAction]:
    """Actions with the same schema become one (the first demo's name and motion, demos counted);
    distinct schemas that share a name are renamed with a suffix so the domain stays well-formed.
    The result is sorted by name."""
    merged: dict[tuple, LearnedAction] = {}
    for act in actions:
        key = act.schema.key
        if key in merged:
            first = merged[key]
            merged[key] = LearnedAction(first.schema, first.steps, first.demos + act.demos)
        else:
            merged[key] = act
    out, names = [], set()
    for act in merged.values():
        name, i = act.schema.name, 2
        while name in names:
            name, i = f"{act.schema.name}_{i}", i + 1
        names.add(name)
        if name != act.schema.name:
            s = act.schema
            act = LearnedAction(
                ActionSchema(name, s.parameters, s.preconditions, s.add, s.delete, s.cost), act.steps, act.demos
            )
        out.append(act)
    return sorted(out, key=lambda a: a.schema.name)  # the domain must not depend on the order demos came in
