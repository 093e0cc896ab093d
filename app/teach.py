"""Teaching: a demonstration is carried out in the cell, recorded, and learned into PDDL actions.

A scripted demo file stands in for a person guiding the arm: each `move` names a reference object and
a tool pose relative to it. The robot goes there; what is recorded is the tool pose it actually
reached, relative to the reference as perceived at the start of the action, together with the
perceived symbolic states before and after the action. The recording is saved (versioned) and the
action library (skills.yaml + domain.pddl) is updated from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from app.cell import Cell
from app.executor import CellExecutor
from app.scene import SceneError, SceneSpec, parse_scene, random_scene, read_yaml
from domains import atomic, library
from domains import pose as P
from domains.atoms import Atom, format_state, parse_atom
from domains.buttons.predicates import vocabulary
from domains.learn import WORLD, GripperCommand, LearnedAction, Move, learn_action, merge
from perception.plugin import Perception
from perception.scene import SceneManager

DEMO_VERSION = 1
RECORDING_VERSION = 1
MODES = ("joint", "linear")


class DemoError(ValueError):
    """A demo file that cannot be taught; the message names the file, the place and what is valid."""


@dataclass(frozen=True)
class DemoStep:
    kind: str  # "move", "open", "close"
    ref: str = WORLD
    relative: np.ndarray | None = None
    mode: str = "joint"


@dataclass(frozen=True)
class DemoAction:
    name: str
    steps: tuple[DemoStep, ...]
    cost: int = 50


@dataclass(frozen=True)
class Demo:
    source: str
    scene: SceneSpec
    actions: tuple[DemoAction, ...]


def parse_demo(data: Any, source: str) -> Demo:
    if not isinstance(data, dict):
        raise DemoError(f"{source}: expected a mapping with 'version', 'scene' and 'actions'")
    if data.get("version") != DEMO_VERSION:
        raise DemoError(f"{source}: 'version' must be {DEMO_VERSION}, got {data.get('version')!r}")
    scene_data = data.get("scene")
    try:
        if isinstance(scene_data, dict) and set(scene_data) == {"seed"}:
            scene = random_scene(int(scene_data["seed"]), allow_side=False)
        elif isinstance(scene_data, dict):
            scene = parse_scene(scene_data, f"{source}: scene")
        else:
            raise DemoError(f"{source}: 'scene' must be a scene mapping or {{seed: N}}")
    except SceneError as exc:
        raise DemoError(str(exc)) from None
    known_refs = [WORLD, *scene.object_names, *vocabulary(scene.object_names).objects]
    actions = []
    raw_actions = data.get("actions")
    if not isinstance(raw_actions, list) or not raw_actions:
        raise DemoError(f"{source}: 'actions' must be a non-empty list")
    for i, a in enumerate(raw_actions, start=1):
        where = f"{source}: action {i}"
        if not isinstance(a, dict) or not isinstance(a.get("name"), str) or not isinstance(a.get("steps"), list):
            raise DemoError(f"{where}: expected a mapping with 'name' (text) and 'steps' (list)")
        steps = []
        for j, s in enumerate(a["steps"], start=1):
            at = f"{where} ({a['name']}), step {j}"
            if s in ("open", "close"):
                steps.append(DemoStep(s))
                continue
            if not isinstance(s, dict) or set(s) != {"move"} or not isinstance(s["move"], dict):
                raise DemoError(f"{at}: expected 'open', 'close' or {{move: {{ref, xyz, rpy_deg, mode}}}}, got {s!r}")
            m = s["move"]
            ref = m.get("ref", WORLD)
            if ref not in known_refs:
                raise DemoError(f"{at}: unknown reference {ref!r}; valid: {', '.join(dict.fromkeys(known_refs))}")
            xyz, rpy = m.get("xyz"), m.get("rpy_deg", [180, 0, 0])
            for key, v in (("xyz", xyz), ("rpy_deg", rpy)):
                if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, int | float) for x in v)):
                    raise DemoError(f"{at}: '{key}' must be a list of 3 numbers, got {v!r}")
            mode = m.get("mode", "joint")
            if mode not in MODES:
                raise DemoError(f"{at}: unknown mode {mode!r}; valid: {', '.join(MODES)}")
            steps.append(DemoStep("move", ref, P.from_rpy(xyz, np.radians(rpy)), mode))
        actions.append(DemoAction(a["name"], tuple(steps), int(a.get("cost", 50))))
    return Demo(source, scene, tuple(actions))


def load_demo(path: str | Path) -> Demo:
    return parse_demo(read_yaml(path, "demo", DemoError), str(path))


@dataclass(frozen=True)
class RecordedAction:
    name: str
    before: frozenset
    after: frozenset
    steps: tuple[tuple[str, Move | GripperCommand], ...]  # (reference constant, step)
    cost: int = 50


def perform(demo: Demo, perception: Perception, cell: Cell | None = None) -> list[RecordedAction]:
    """Carry the demo out in a cell (its own scene unless one is given) and record it."""
    own = cell is None
    cell = cell or Cell(demo.scene)
    try:
        executor = CellExecutor(cell, perception, SceneManager(cell.scene.object_names))
        recorded = []
        for action in demo.actions:
            before = executor.perceive()
            refs = {st.ref for st in action.steps if st.kind == "move"}
            ref_poses = {r: np.eye(4) if r == WORLD else executor.perceived_pose(r) for r in refs}
            steps: list[tuple[str, Move | GripperCommand]] = []
            for k, step in enumerate(action.steps, start=1):
                label = f"{action.name} step {k}"
                if step.kind in ("open", "close"):
                    expect = _nearest_button(executor) if step.kind == "close" else None
                    error = executor.gripper(step.kind, expect)
                    if error:
                        raise DemoError(f"{demo.source}: {label}: {error}")
                    steps.append((WORLD, GripperCommand(step.kind)))
                    continue
                ref_pose = ref_poses[step.ref]
                if ref_pose is None:
                    raise DemoError(f"{demo.source}: {label}: reference {step.ref} is not perceived")
                target = ref_pose @ step.relative
                try:
                    if step.mode == "linear":
                        cell.motion.move_linear(target, label)
                    else:
                        cell.motion.move_to(target, label)
                except ValueError as exc:
                    raise DemoError(f"{demo.source}: {label}: {exc}") from None
                executor._fresh = False
                reached = cell.arm.tcp_pose()
                steps.append((step.ref, Move(step.ref, P.inverse(ref_pose) @ reached, step.mode, P.yaw(reached))))
            after = executor.perceive()
            recorded.append(RecordedAction(action.name, before, after, tuple(steps), action.cost))
        return recorded
    finally:
        if own:
            cell.close()


def _nearest_button(executor: CellExecutor) -> str | None:
    """What a person teaching would say they grasped: the button nearest the tool, as perceived when
    the action began (nothing has moved it since; looking again would take the arm off the part)."""
    from domains.buttons.catalogue import BUTTONS

    tcp = executor.cell.arm.tcp_pose()[:3, 3]
    best = None
    for d in executor.detections:
        if d.name in BUTTONS:
            dist = float(np.linalg.norm(d.pose[:3, 3] - tcp))
            if dist < 0.03 and (best is None or dist < best[0]):
                best = (dist, d.name)
    return None if best is None else best[1]


def learn(recorded: list[RecordedAction]) -> list[LearnedAction]:
    vocab = vocabulary()
    return [learn_action(r.name, r.before, r.after, list(r.steps), vocab, r.cost) for r in recorded]


def recording_dict(demo: Demo, recorded: list[RecordedAction]) -> dict:
    from domains.library import pose_dict

    out = []
    for r in recorded:
        steps = []
        for ref, st in r.steps:
            if isinstance(st, Move):
                steps.append(
                    {"move": {"ref": ref, "mode": st.mode, "world_yaw": st.world_yaw, **pose_dict(st.relative)}}
                )
            else:
                steps.append(st.command)
        out.append(
            {
                "name": r.name,
                "cost": r.cost,
                "before": format_state(r.before),
                "after": format_state(r.after),
                "steps": steps,
            }
        )
    return {"version": RECORDING_VERSION, "demo": demo.source, "scene": demo.scene.to_dict(), "actions": out}


def recording_from_dict(data: dict, source: str) -> list[RecordedAction]:
    from domains.library import pose_from

    if not isinstance(data, dict) or data.get("version") != RECORDING_VERSION:
        raise DemoError(f"{source}: not a recording of version {RECORDING_VERSION}")
    out = []
    for a in data["actions"]:
        steps = []
        for st in a["steps"]:
            if isinstance(st, str):
                steps.append((WORLD, GripperCommand(st)))
            else:
                m = st["move"]
                steps.append((m["ref"], Move(m["ref"], pose_from(m), m["mode"], float(m["world_yaw"]))))
        out.append(
            RecordedAction(
                a["name"],
                frozenset(parse_atom(x) for x in a["before"]),
                frozenset(parse_atom(x) for x in a["after"]),
                tuple(steps),
                int(a["cost"]),
            )
        )
    return out


def save_recording(path: Path, demo: Demo, recorded: list[RecordedAction]) -> Path:
    atomic.write_text(path, yaml.safe_dump(recording_dict(demo, recorded), sort_keys=False))
    return path


def update_library(new: list[LearnedAction], folder: Path, fresh: bool) -> list[LearnedAction]:
    existing = [] if fresh or not (folder / "skills.yaml").exists() else library.load(folder)
    actions = merge(existing + new)
    library.save(actions, vocabulary(), folder)
    return actions


def describe(action: LearnedAction) -> str:
    s = action.schema

    def atoms(xs: tuple[Atom, ...]) -> str:
        return ", ".join(map(str, xs)) or "-"

    params = ", ".join(f"{v} - {t}" for v, t in s.parameters)
    return (
        f"{s.name}({params})  pre: {atoms(s.preconditions)}  add: {atoms(s.add)}  "
        f"del: {atoms(s.delete)}  cost {s.cost}  [{action.demos} demo(s), {len(action.steps)} steps]"
    )
