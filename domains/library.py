"""The learned-action library on disk: `skills.yaml` (motions, versioned) beside `domain.pddl`.

PDDL has no place for motions, so the taught steps of each action live in a YAML file of their own;
both files are written atomically and always together, from the same list of actions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from domains import atomic
from domains.atoms import Atom, Vocabulary
from domains.learn import ActionSchema, GripperCommand, LearnedAction, Move
from domains.pddl import domain_pddl

SCHEMA_VERSION = 1
DOMAIN_DIR = Path(__file__).resolve().parent / "buttons"


class LibraryError(ValueError):
    """A skills file that cannot be read; the message names the file and the field."""


def _atom_text(a: Atom) -> str:
    return f"{a.predicate}({', '.join(a.args)})"


def pose_dict(t: np.ndarray) -> dict:
    return {
        "xyz": [round(float(v), 7) for v in t[:3, 3]],
        "quat_xyzw": [round(float(v), 8) for v in Rotation.from_matrix(t[:3, :3]).as_quat()],
    }


def pose_from(d: dict) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = Rotation.from_quat(d["quat_xyzw"]).as_matrix()
    t[:3, 3] = d["xyz"]
    return t


def to_dict(actions: list[LearnedAction]) -> dict:
    out = []
    for act in actions:
        s = act.schema
        steps = []
        for st in act.steps:
            if isinstance(st, Move):
                steps.append(
                    {
                        "move": {
                            "ref": st.ref,
                            "mode": st.mode,
                            "world_yaw": round(st.world_yaw, 7),
                            **pose_dict(st.relative),
                        }
                    }
                )
            else:
                steps.append(st.command)
        out.append(
            {
                "name": s.name,
                "cost": s.cost,
                "demos": act.demos,
                "parameters": [[v, t] for v, t in s.parameters],
                "preconditions": [_atom_text(a) for a in s.preconditions],
                "add": [_atom_text(a) for a in s.add],
                "delete": [_atom_text(a) for a in s.delete],
                "steps": steps,
            }
        )
    return {"version": SCHEMA_VERSION, "actions": out}


def from_dict(data: dict, source: str = "skills") -> list[LearnedAction]:
    from domains.atoms import parse_atom

    if not isinstance(data, dict) or data.get("version") != SCHEMA_VERSION:
        raise LibraryError(f"{source}: expected a skills file of version {SCHEMA_VERSION}")
    actions = []
    for i, a in enumerate(data.get("actions", [])):
        try:
            schema = ActionSchema(
                a["name"],
                tuple((v, t) for v, t in a["parameters"]),
                tuple(parse_atom(x) for x in a["preconditions"]),
                tuple(parse_atom(x) for x in a["add"]),
                tuple(parse_atom(x) for x in a["delete"]),
                int(a.get("cost", 50)),
            )
            steps = []
            for st in a["steps"]:
                if isinstance(st, str):
                    steps.append(GripperCommand(st))
                else:
                    m = st["move"]
                    steps.append(Move(m["ref"], pose_from(m), m.get("mode", "joint"), float(m.get("world_yaw", 0.0))))
        except (KeyError, TypeError, ValueError) as exc:
            raise LibraryError(f"{source}: action #{i + 1}: malformed ({exc})") from None
        actions.append(LearnedAction(schema, tuple(steps), int(a.get("demos", 1))))
    return actions


def save(actions: list[LearnedAction], vocab: Vocabulary, folder: Path = DOMAIN_DIR) -> tuple[Path, Path]:
    skills = folder / "skills.yaml"
    domain = folder / "domain.pddl"
    atomic.write_text(skills, yaml.safe_dump(to_dict(actions), sort_keys=False))
    atomic.write_text(domain, domain_pddl([a.schema for a in actions], vocab))
    return skills, domain


def load(folder: Path = DOMAIN_DIR) -> list[LearnedAction]:
    path = folder / "skills.yaml"
    if not path.exists():
        raise LibraryError(f"{path}: no learned actions yet; run `teachcell teach --demo demos/<file>.yaml` first")
    return from_dict(yaml.safe_load(path.read_text()), str(path))
