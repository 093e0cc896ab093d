"""Telling look-alikes apart by looking closer: pick a candidate, show its face to the camera, decide.

The red and the arrow button have the same body, so the grasp is the same whichever one it is. When a
goal names one of them and perception sees only `unknown_button`s (faces too small, turned away or
covered), the executor picks the most confident candidate with the taught pick, holds it up at an
inspection pose close to the camera, and perceives again. If it is the one wanted, it stays in the hand
and planning goes on from there; if it is the other, it is put back where it was taken, and the
executor remembers which one it is, so the one left is named by elimination. If the face still cannot
be read, the part is put back and the episode stops `ambiguous`: never a guess.
"""

from __future__ import annotations

import numpy as np

from domains import pose as P
from domains.atoms import Atom
from domains.buttons.catalogue import BUTTONS, LOOK_ALIKES
from domains.buttons.catalogue import UNKNOWN_BUTTON as UNKNOWN
from domains.planner import PlanStep
from perception.plugin import Detection
from skills.trees import plan_tree, setup_tree, tick_to_end

INSPECT_POSE = P.make((0.50, -0.02, 0.22), P.rot_x(np.pi))  # tool down, the held face up at the camera
NEAR_TOOL = 0.06  # m: a detection this close to the tool is the held part
SAME_PLACE = 0.015  # m: an unknown this close to where a part was put back is that part
LIFT = 0.06  # m above the grasp pose before going back down to put a part back


def needs_inspection(goals: list[Atom], detections: list[Detection], inventory, held: str | None) -> str | None:
    """The look-alike a goal names that perception has not named, while some part is only 'a button'."""
    named = {d.name for d in detections if d.name}
    if held is not None or not any(d.label == UNKNOWN and d.name is None for d in detections):
        return None
    for goal in goals:
        for arg in goal.args:
            if arg in LOOK_ALIKES and arg in inventory and arg not in named:
                return arg
    return None


def apply_identities(detections: list[Detection], identities: dict[str, np.ndarray], inventory) -> list[Detection]:
    """Unknowns named from what the executor already knows: where each look-alike was last seen named
    or was let go of (`identities`, updated here from every named sighting), a single look-alike left
    unnamed is the single unknown left. Places are compared on the table plane: parts do not stack."""
    out = list(detections)
    for d in out:
        if d.name in LOOK_ALIKES:
            identities[d.name] = d.pose[:3, 3].copy()
    named = {d.name for d in out if d.name}
    for i, d in enumerate(out):
        if d.name is None and d.label == UNKNOWN:
            for name, where in identities.items():
                if name not in named and np.linalg.norm(d.pose[:2, 3] - where[:2]) < SAME_PLACE:
                    out[i] = Detection(name, d.pose, d.score, name)
                    named.add(name)
                    break
    unknown = [i for i, d in enumerate(out) if d.name is None and d.label == UNKNOWN]
    missing = [n for n in LOOK_ALIKES if n in inventory and n not in named]
    if len(unknown) == 1 and len(missing) == 1:
        d = out[unknown[0]]
        out[unknown[0]] = Detection(missing[0], d.pose, d.score, missing[0])
    return out


def _pick_step(actions: dict, name: str) -> PlanStep | None:
    """The taught pick-from-the-table action for a button of this type, grounded on it."""
    wanted = BUTTONS[name].pddl_type.lower()
    for action in actions.values():
        schema = action.schema
        takes = any(a.predicate == "is_grasped" for a in schema.add)
        from_table = any(a.predicate == "is_on_table" for a in schema.preconditions)
        types = [t.lower() for _, t in schema.parameters]
        if takes and from_table and wanted in types:
            args = tuple(name if t == wanted else "gripper" for t in types)
            return PlanStep(schema.name, args)
    return None


def inspect(executor, actions: dict, wanted: str, log: list) -> str:
    """Pick the likeliest unknown as `wanted`, look at it up close, and act on what is seen.
    Returns "confirmed" (it is in the hand), "other" (it was the other look-alike, put back), or
    "ambiguous" (still unreadable, put back), or a one-line failure."""
    unknowns = [d for d in executor.detections if d.label == UNKNOWN and d.name is None]
    candidate = max(unknowns, key=lambda d: d.score)
    executor.detections = [
        Detection(wanted, d.pose, d.score, wanted) if d is candidate else d for d in executor.detections
    ]
    executor._state = executor.scene.state(executor.detections, None, executor.cell.backend.gripper_width())
    executor._fresh = True
    step = _pick_step(actions, wanted)
    if step is None:
        return f"no taught action picks a {BUTTONS[wanted].pddl_type} from the table"
    tree = plan_tree(actions, [step], name=f"inspect: pick a candidate for {wanted}")
    setup_tree(tree, executor, log)
    if tick_to_end(tree).name != "SUCCESS":
        return f"the candidate for {wanted} could not be picked"
    grasp = executor.last_grasp_pose
    executor.cell.motion.move_to(INSPECT_POSE, "inspection pose", check=executor.checks(wanted))
    executor._fresh = False
    executor.use_perceive_pose = False  # look from here: the part is held up to the camera
    try:
        executor.perceive()
    finally:
        executor.use_perceive_pose = True
    tcp = executor.cell.backend.tcp_pose()[:3, 3]
    seen = [d for d in executor.detections if np.linalg.norm(d.pose[:3, 3] - tcp) < NEAR_TOOL]
    label = next((d.label for d in seen if d.label in LOOK_ALIKES), None)
    executor.events.append({"event": "inspected", "wanted": wanted, "saw": label or "unreadable"})
    log.append(
        {
            "node": "inspect",
            "status": "SUCCESS" if label else "FAILURE",
            "detail": f"held up a candidate for {wanted}: {label or 'face unreadable'}",
        }
    )
    if label == wanted:
        executor.believed_held = wanted
        return "confirmed"
    executor.believed_held = label or wanted
    _put_back(executor, grasp, label or wanted)
    if label is None:
        executor.identities.pop(wanted, None)  # nothing was learnt about it
    return "other" if label else "ambiguous"


def _put_back(executor, grasp: np.ndarray, name: str) -> None:
    """Down to the pose the part was grasped at, open, and straight up: it stands where it stood."""
    motion, check = executor.cell.motion, executor.checks(name)
    motion.move_to(P.make((0, 0, LIFT)) @ grasp, "put back (above)", check=check)
    motion.move_linear(grasp, "put back (down)", check=check)
    executor.gripper("open", None)
    motion.move_linear(P.make((0, 0, LIFT)) @ grasp, "put back (retreat)", check=executor.checks(name))
    executor._fresh = False
