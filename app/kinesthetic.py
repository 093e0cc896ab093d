"""Kinesthetic teaching: the arm goes torque-free with gravity compensation and a person drags it.

The joint servos are switched off and every tick each joint gets exactly the torque that holds the
arm against gravity (Pinocchio's RNEA at zero velocity and acceleration) plus a little viscous damping,
so the arm floats where it is left and moves wherever a hand (in the GUI: the mouse) pushes it.
Keys record what a person would mark on a teach pendant:

    w  waypoint (joint move)          l  waypoint (straight-line move)
    r  cycle the reference object     (default: the perceived object nearest the tool)
    c  close the gripper              o  open the gripper
    e  end the action                 q  finish teaching

Events are plain strings, so tests inject them; `run_gui` only turns pybullet key presses into them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from app.cell import Cell
from app.executor import CellExecutor
from app.teach import RecordedAction, _nearest_button
from domains import pose as P
from domains.buttons.catalogue import BUTTONS
from domains.learn import WORLD, GripperCommand, Move

# N m s / rad per joint: enough to stop drift, light enough to push by hand. Applied explicitly, so each
# must stay below 2 I / dt for the joint's inertia I: the wrist (I about 0.003 kg m^2) diverges at 2.0.
DAMPING = np.array([2.0, 2.0, 1.5, 0.3, 0.3, 0.3])
KEYS = {"w": "waypoint", "l": "linear", "r": "reference", "c": "close", "o": "open", "e": "end", "q": "quit"}
NEAREST = "nearest"


def suggest_name(before: frozenset, after: frozenset) -> str:
    """A readable action name from what changed (pick / insert / take_out + the object's kind)."""
    added, deleted = after - before, before - after
    preds = {a.predicate for a in added}
    obj = next((a.args[0] for a in added | deleted if a.args and a.args[0] in BUTTONS), None)
    kind = "small" if obj and BUTTONS[obj].pddl_type == "SmallButton" else "large" if obj else "object"
    if "is_button_in_slot" in preds:
        return f"insert_{kind}"
    if "is_grasped" in preds:
        came_from_slot = any(a.predicate == "is_button_in_slot" for a in deleted)
        return f"{'take_out' if came_from_slot else 'pick'}_{kind}"
    return "action"


@dataclass
class KinestheticTeacher:
    cell: Cell
    executor: CellExecutor
    reference: str = NEAREST
    recorded: list[RecordedAction] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    finished: bool = False
    _before: frozenset | None = None
    _ref_poses: dict = field(default_factory=dict)
    _steps: list = field(default_factory=list)

    def __post_init__(self) -> None:
        arm = self.cell.arm
        # The person holds the arm: perception must not drive it to the perceive pose under them.
        self.executor.use_perceive_pose = False
        # Switch the position servos off: a zero-force velocity motor is pybullet's way to free a joint.
        pb.setJointMotorControlArray(
            arm.body, arm.joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(arm.joints), physicsClientId=self.cell.client
        )
        self._begin_action()

    # -- physics ------------------------------------------------------------------------------
    def tick(self, steps: int = 1) -> None:
        """Advance the world with the arm held only by gravity compensation and damping."""
        arm = self.cell.arm
        for _ in range(steps):
            q, qd = arm.q(), arm.qd()
            tau = self.cell.kin.gravity(q) - DAMPING * qd
            # One call a joint: pybullet 3.2.7's setJointMotorControlArray ignores TORQUE_CONTROL forces
            # (measured: the arm sagged 59 mm in a second with it, 0 mm with this).
            for j, t in zip(arm.joints, tau, strict=True):
                pb.setJointMotorControl2(
                    arm.body, j, pb.TORQUE_CONTROL, force=float(t), physicsClientId=self.cell.client
                )
            self.cell.step()

    # -- events -------------------------------------------------------------------------------
    def _begin_action(self) -> None:
        self.executor._fresh = False
        self._before = self.executor.perceive()
        self._ref_poses = {}
        self._steps = []

    def _candidates(self) -> list[str]:
        names = [n for n in self.cell.scene.object_names]
        from domains.buttons.catalogue import BOARDS

        slots = [s for b in names if b in BOARDS for s in BOARDS[b].slot_names]
        return [NEAREST, *[n for n in names if n in BUTTONS], *slots, WORLD]

    def _resolve_reference(self) -> str:
        if self.reference != NEAREST:
            return self.reference
        tcp = self.cell.arm.tcp_pose()[:3, 3]
        best, best_d = WORLD, np.inf
        for name in self._candidates()[1:-1]:
            pose = self.executor.perceived_pose(name)
            if pose is not None and np.linalg.norm(pose[:3, 3] - tcp) < best_d:
                best, best_d = name, float(np.linalg.norm(pose[:3, 3] - tcp))
        return best

    def handle(self, event: str) -> str:
        """Process one event (a key name or its meaning); returns what happened, for the user."""
        event = KEYS.get(event, event)
        if event in ("waypoint", "linear"):
            ref = self._resolve_reference()
            if ref not in self._ref_poses:  # poses as perceived when the action began
                self._ref_poses[ref] = np.eye(4) if ref == WORLD else self.executor.perceived_pose(ref)
            reached = self.cell.arm.tcp_pose()
            rel = P.inverse(self._ref_poses[ref]) @ reached
            mode = "linear" if event == "linear" else "joint"
            self._steps.append((ref, Move(ref, rel, mode, P.yaw(reached))))
            msg = f"waypoint {len(self._steps)} ({mode}) relative to {ref}: {P.describe(rel)}"
        elif event == "reference":
            options = self._candidates()
            self.reference = options[(options.index(self.reference) + 1) % len(options)]
            msg = f"reference: {self.reference}"
        elif event in ("close", "open"):
            expect = _nearest_button(self.executor) if event == "close" else None
            error = self.executor.gripper(event, expect)
            self.executor._fresh = False
            self._steps.append((WORLD, GripperCommand(event)))
            msg = error or f"gripper {event}" + (f" on {expect}" if expect else "")
        elif event == "end":
            if not self._steps:
                return self._say("nothing recorded in this action yet")
            self.executor._fresh = False
            after = self.executor.perceive()
            name = suggest_name(self._before, after)
            self.recorded.append(RecordedAction(name, self._before, after, tuple(self._steps)))
            changed = sorted(str(a) for a in after ^ self._before)
            msg = f"action {len(self.recorded)} '{name}' ended: changed {', '.join(changed) or 'nothing'}"
            self._begin_action()
        elif event == "quit":
            self.finished = True
            msg = f"teaching finished: {len(self.recorded)} action(s)"
        else:
            msg = f"unknown key {event!r}; keys: " + ", ".join(f"{k}={v}" for k, v in KEYS.items())
        return self._say(msg)

    def _say(self, msg: str) -> str:
        self.messages.append(msg)
        return msg


def run_gui(teacher: KinestheticTeacher) -> list[RecordedAction]:
    """Poll pybullet's keyboard in the GUI until `q`; drag the arm with the mouse meanwhile."""
    client = teacher.cell.client
    print(__doc__.split("Keys record")[1])
    while not teacher.finished and pb.isConnected(client):
        for key, state in pb.getKeyboardEvents(physicsClientId=client).items():
            if state & pb.KEY_WAS_TRIGGERED and 0 <= key < 256 and chr(key) in KEYS:
                print(teacher.handle(chr(key)))
        teacher.tick(4)
    return teacher.recorded
