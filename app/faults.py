"""Injected faults: things that go wrong in a real cell, made to happen on purpose, seeded and reported.

`KIND@STEP[:VALUE]` fires once, during the STEP-th action of the first plan:

    jam     the held button is offset sideways (VALUE mm, default 5) as it descends: it meets the rim
    drop    the grasp fails after the lift: the button slips out of the fingers and falls
    nudge   the action's reference object (a button, or a board with what sits in it) is moved
            VALUE cm (default 5: clear of the open fingers) in a seeded direction after the action
            has perceived it
    miss    the action's first perception loses the detection of its reference object
    noise   the action's first perception gets pose noise of VALUE mm / degrees (default 3)
    stick   the valve does not open at the action's release: the fingers stay shut on the part

The robot is never told: it has to notice from its own signals and fresh perception.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS, seen_as

KINDS = {"jam": 5.0, "drop": 0.0, "nudge": 5.0, "miss": 0.0, "noise": 3.0, "stick": 0.0}


class FaultError(ValueError):
    """A malformed --inject argument."""


@dataclass
class Fault:
    kind: str
    step: int
    value: float
    fired: bool = False
    detail: str = ""


def parse_fault(text: str) -> Fault:
    try:
        kind, rest = text.split("@", 1)
        step_text, _, value_text = rest.partition(":")
        step = int(step_text)
        value = float(value_text) if value_text else KINDS[kind]
    except (ValueError, KeyError):
        raise FaultError(
            f"malformed fault {text!r}; expected KIND@STEP[:VALUE] with KIND one of {', '.join(KINDS)}, "
            "e.g. jam@2 or nudge@1:4"
        ) from None
    if step < 1:
        raise FaultError(f"fault {text!r}: STEP counts plan actions from 1")
    return Fault(kind, step, value)


@dataclass
class FaultInjector:
    faults: list[Fault]
    seed: int = 0
    active: bool = True
    rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def _due(self, kind: str, action: int) -> Fault | None:
        if not self.active:
            return None
        for f in self.faults:
            if f.kind == kind and f.step == action and not f.fired:
                return f
        return None

    def report(self) -> list[dict]:
        return [
            {"kind": f.kind, "step": f.step, "value": f.value, "fired": f.fired, "detail": f.detail}
            for f in self.faults
        ]

    # -- hooks the executor calls -------------------------------------------------------------
    def perception(self, action: int, detections: list, reference: str | None) -> list:
        f = self._due("miss", action)
        if f and reference:
            seen = seen_as(reference)
            f.fired, f.detail = True, f"detection of {seen} dropped"
            return [d for d in detections if d.name != seen]
        f = self._due("noise", action)
        if f:
            f.fired, f.detail = True, f"pose noise {f.value:g} mm / {f.value:g} deg on every detection"
            out = []
            for d in detections:
                pose = d.pose.copy()
                pose[:3, 3] += self.rng.normal(0, f.value / 1000, 3)
                pose[:3, :3] = (
                    Rotation.from_rotvec(self.rng.normal(0, np.radians(f.value), 3)).as_matrix() @ pose[:3, :3]
                )
                out.append(type(d)(d.label, pose, d.score, d.name))
            return out
        return detections

    def before_moves(self, action: int, cell, reference: str | None) -> None:
        f = self._due("nudge", action)
        if not f or reference is None:
            return
        angle = self.rng.uniform(-np.pi, np.pi)
        shift = np.array([np.cos(angle), np.sin(angle), 0.0]) * f.value / 100
        board = seen_as(reference) if "_slot" in reference else None
        names = [reference] if reference in BUTTONS else [board] if board in BOARDS else []
        if board in BOARDS:  # what sits in the board moves with it
            slots = BOARDS[board].slot_poses(cell.pose(board))
            for b in BUTTONS:
                if b in cell.bodies and any(
                    np.linalg.norm(cell.pose(b)[:3, 3] - s[:3, 3]) < 0.02 for s in slots.values()
                ):
                    names.append(b)
        for name in names:
            pose = P.make(shift) @ cell.pose(name)
            pos, quat = P.to_xyz_quat(pose)
            pb.resetBasePositionAndOrientation(cell.bodies[name], pos, quat, physicsClientId=cell.client)
        f.fired, f.detail = True, f"moved {', '.join(names)} by {f.value:g} cm toward {np.degrees(angle):.0f} deg"

    def insertion_offset(self, action: int) -> np.ndarray:
        f = self._due("jam", action)
        if not f:
            return np.zeros(3)
        angle = self.rng.uniform(-np.pi, np.pi)
        f.fired, f.detail = True, f"insertion target offset {f.value:g} mm toward {np.degrees(angle):.0f} deg"
        return np.array([np.cos(angle), np.sin(angle), 0.0]) * f.value / 1000

    def valve_stuck(self, action: int) -> bool:
        """Whether this release's valve stays shut (the executor then does not open the fingers)."""
        f = self._due("stick", action)
        if f:
            f.fired, f.detail = True, "the valve stayed shut at the release: the fingers did not open"
        return f is not None

    def after_lift(self, action: int, cell) -> None:
        f = self._due("drop", action)
        if not f or cell.gripper.held is None:
            return
        name = cell.held_object()
        body = cell.gripper.held
        pb.removeConstraint(cell.gripper._constraint, physicsClientId=cell.client)
        cell.gripper._constraint = None
        cell.gripper.held = None
        # the part slides out below the fingertips and falls; the closed fingers then meet each other
        pose = P.make((0, 0, -0.03)) @ cell.pose(name)
        pos, quat = P.to_xyz_quat(pose)
        pb.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=cell.client)
        cell.wait(1.0)
        f.fired, f.detail = True, f"{name} slipped out of the gripper after the lift"
