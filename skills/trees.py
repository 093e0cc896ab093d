"""Behaviour trees for plans of learned actions (py_trees).

Each action becomes the post-condition / pre-condition / action idiom:

    Selector(memory) "<action>"
      CheckAtoms "effects hold?"          -> success skips the action (already true)
      Sequence(memory) "do <action>"
        CheckAtoms "preconditions hold?"  (fresh perception)
        Move / Gripper steps              (taught motions re-targeted on the perceived pose)
        CheckAtoms "effects hold?"        (fresh perception)

Trees are built without a cell: the executor is handed to every node at `setup(executor=...)`, so a tree
can be built, rendered and ticked against a scripted executor in tests.
"""

from __future__ import annotations

from typing import Protocol

import py_trees
from py_trees.common import Status

from domains.atoms import Atom
from domains.learn import GripperCommand, LearnedAction, Move


class Executor(Protocol):
    """What the tree needs from the cell. Each call does its work and returns an error text or None;
    `action` is the 1-based position of the calling action in the plan."""

    def perceive(self, action: int = 0) -> frozenset: ...

    def move(self, step: Move, bindings: dict[str, str], label: str, action: int = 0) -> str | None: ...

    def gripper(self, command: str, expect: str | None, action: int = 0) -> str | None: ...


class _ExecutorNode(py_trees.behaviour.Behaviour):
    action: int = 0  # 1-based index of the action in the plan this node belongs to

    def setup(self, **kwargs) -> None:
        self.executor: Executor = kwargs["executor"]
        self.log: list = kwargs.get("log", [])

    def _record(self, ok: bool, detail: str, **extra) -> Status:
        self.log.append({"node": self.name, "status": "SUCCESS" if ok else "FAILURE", "detail": detail, **extra})
        self.feedback_message = detail
        return Status.SUCCESS if ok else Status.FAILURE


class CheckAtoms(_ExecutorNode):
    """Perceive afresh and check that all `atoms` hold (`negated`: that none of them holds)."""

    def __init__(self, name: str, atoms: frozenset, negated: frozenset = frozenset(), silent: bool = False):
        super().__init__(name)
        self.atoms, self.negated, self.silent = atoms, negated, silent

    def update(self) -> Status:
        state = self.executor.perceive(action=self.action)
        missing = sorted(str(a) for a in self.atoms - state)
        present = sorted(str(a) for a in self.negated & state)
        ok = not missing and not present
        detail = "all hold" if ok else "; ".join([*(f"missing {m}" for m in missing), *(f"still {p}" for p in present)])
        if self.silent and not ok:
            self.feedback_message = detail
            return Status.FAILURE
        return self._record(ok, detail, atoms=sorted(map(str, self.atoms)), absent=sorted(map(str, self.negated)))


class MoveStep(_ExecutorNode):
    def __init__(self, name: str, step: Move, bindings: dict[str, str]):
        super().__init__(name)
        self.step, self.bindings = step, bindings

    def update(self) -> Status:
        error = self.executor.move(self.step, self.bindings, self.name, action=self.action)
        return self._record(error is None, error or "reached")


class GripperStep(_ExecutorNode):
    def __init__(self, name: str, command: str, expect: str | None):
        super().__init__(name)
        self.command, self.expect = command, expect

    def update(self) -> Status:
        error = self.executor.gripper(self.command, self.expect, action=self.action)
        return self._record(error is None, error or self.command)


def _grasp_target(action: LearnedAction, bindings: dict[str, str]) -> str | None:
    for atom in action.schema.add:
        if atom.predicate == "is_grasped":
            return bindings[atom.args[0]]
    return None


def action_subtree(action: LearnedAction, args: tuple[str, ...], index: int = 0) -> py_trees.behaviour.Behaviour:
    """The PPA subtree of one grounded action (see the module docstring)."""
    schema = action.schema
    bindings = schema.bindings(args)
    pre, add, delete = schema.ground(args)
    label = f"{schema.name}({', '.join(args)})"
    n = f"{index + 1}."  # every node name unique: graphviz output merges nodes that share a name
    steps: list[py_trees.behaviour.Behaviour] = [CheckAtoms(f"{n}0 pre: {label}", pre)]
    target = _grasp_target(action, bindings)
    for i, step in enumerate(action.steps, start=1):
        if isinstance(step, Move):
            ref = bindings.get(step.ref, step.ref)
            steps.append(MoveStep(f"{n}{i} {step.mode} move rel. {ref}", step, bindings))
        elif isinstance(step, GripperCommand):
            expect = target if step.command == "close" else None
            steps.append(GripperStep(f"{n}{i} {step.command} gripper", step.command, expect))
    steps.append(CheckAtoms(f"{n}{len(action.steps) + 1} effects: {label}", add, delete - add))
    already = CheckAtoms(f"{n} done already? {label}", add, delete - add, silent=True)
    for node in (*steps, already):
        node.action = index + 1
    return py_trees.composites.Selector(
        f"{n} {label}",
        memory=True,
        children=[already, py_trees.composites.Sequence(f"{n} do {label}", memory=True, children=steps)],
    )


def plan_tree(actions: dict[str, LearnedAction], plan_steps, name: str = "plan") -> py_trees.behaviour.Behaviour:
    """A memory sequence of action subtrees, in plan order (an empty plan succeeds at once)."""
    children = [action_subtree(actions[s.action], s.args, i) for i, s in enumerate(plan_steps)]
    if not children:
        children = [py_trees.behaviours.Success("goal already holds")]
    return py_trees.composites.Sequence(name, memory=True, children=children)


def setup_tree(root: py_trees.behaviour.Behaviour, executor: Executor, log: list) -> None:
    for node in root.iterate():
        node.setup(executor=executor, log=log)


def tick_to_end(root: py_trees.behaviour.Behaviour, max_ticks: int = 1000) -> Status:
    for _ in range(max_ticks):
        root.tick_once()
        if root.status != Status.RUNNING:
            return root.status
    return root.status


def ascii_tree(root: py_trees.behaviour.Behaviour, with_status: bool = True) -> str:
    return py_trees.display.unicode_tree(root, show_status=with_status)


def render_png(root: py_trees.behaviour.Behaviour, path) -> str | None:
    """Write the tree as PNG (needs graphviz's `dot`); returns the path, or None with no graphviz."""
    import contextlib
    import io
    import os
    import shutil
    import tempfile

    if shutil.which("dot") is None:
        return None
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        with contextlib.redirect_stdout(io.StringIO()):  # py_trees prints every file it writes
            written = py_trees.display.render_dot_tree(root, name="tree", target_directory=tmp)
        os.replace(written["png"], path)
    return path


STATUS_COLOURS = {"SUCCESS": "#9be29b", "FAILURE": "#f29b9b", "RUNNING": "#f6e58d", "INVALID": "#dddddd"}


def _dot_png(dot: str, path) -> str | None:
    """Run graphviz's `dot` on `dot` source into `path` (atomically); None when graphviz is missing."""
    import os
    import shutil
    import subprocess

    exe = shutil.which("dot")
    if exe is None:
        return None
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp.png"
    subprocess.run([exe, "-Tpng", "-o", tmp], input=dot.encode(), check=True, capture_output=True)
    os.replace(tmp, path)
    return path


def _quote(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def render_status_png(root: py_trees.behaviour.Behaviour, path) -> str | None:
    """The tree as PNG with every node filled by its final status (green success, red failure, yellow
    running, grey never ticked) and the status written under its name: where an episode stopped."""
    lines = ["digraph tree {", "  rankdir=TB; node [style=filled, fontname=Helvetica, fontsize=10];"]
    ids: dict[int, str] = {}
    for node in root.iterate():
        ids[id(node)] = f"n{len(ids)}"
        status = node.status.name
        if isinstance(node, py_trees.composites.Sequence):
            shape, kind = "box", "-> "
        elif isinstance(node, py_trees.composites.Selector):
            shape, kind = "octagon", "? "
        else:
            shape, kind = "ellipse", ""
        lines.append(
            f'  {ids[id(node)]} [label="{_quote(kind + node.name)}\\n{status}", shape={shape}, '
            f'fillcolor="{STATUS_COLOURS.get(status, "#ffffff")}"];'
        )
    for node in root.iterate():
        for child in getattr(node, "children", []):
            lines.append(f"  {ids[id(node)]} -> {ids[id(child)]};")
    lines.append("}")
    return _dot_png("\n".join(lines), path)


def render_plans_png(roots: list[py_trees.behaviour.Behaviour], path) -> str | None:
    """Every plan of an episode as a row of its actions, coloured by how each action's subtree ended:
    the first plan, then each re-plan made from what was perceived after a failure."""
    lines = ["digraph plans {", "  rankdir=LR; node [shape=box, style=filled, fontname=Helvetica, fontsize=10];"]
    for a, root in enumerate(roots, start=1):
        names = [f"p{a}_{i}" for i in range(len(root.children))]
        lines.append(f'  p{a} [label="plan {a}", shape=plaintext, style=""];')
        for name, child in zip(names, root.children, strict=True):
            status = child.status.name
            label = child.name.split(" ", 1)[-1]
            colour = STATUS_COLOURS.get(status, "#ffffff")
            lines.append(f'  {name} [label="{_quote(label)}\\n{status}", fillcolor="{colour}"];')
        lines.append("  " + " -> ".join([f"p{a}", *names]) + ";")
    lines.append("}")
    return _dot_png("\n".join(lines), path)


__all__ = ["Atom", "CheckAtoms", "GripperStep", "MoveStep", "action_subtree", "plan_tree", "tick_to_end"]
