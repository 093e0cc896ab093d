"""The pneumatic parallel gripper: binary open/close, a grasp only when both fingers squeeze the part.

A valve-driven gripper has no position control: closing drives both fingers with a fixed force until
they stop, on the part or on each other. The part counts as held (and a fixed constraint with a
finite force stands in for friction) only when both pads press on the same body along the closing
axis, inside their friction cone; anything else is a miss and is reported as one. The valve keeps
pressing while it is shut, so a part one pad pins against something (a seated button pressed against
its hole's wall) is clamped the moment it comes free and the other pad reaches it (`clamp`). The
constraint's force limit is the grasp's stiffness: a held button can still be pushed off-line by a
rim, which is what lets a misaligned insertion jam honestly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from domains import pose as P
from skills.arm import joint_indices
from skills.robot_model import FINGER_FORCE, FINGER_JOINTS, FINGER_OPEN_FORCE, FINGER_STROKE, TCP_FRAME

GRASP_FORCE_LIMIT = 60.0  # N, maximum force of the grasp constraint (its stiffness limit)
FINGER_SPEED = 0.15  # m/s
MAX_ACTUATION_STEPS = 120  # half a second at 240 Hz, a pneumatic stroke
RELEASE_STEPS = 24  # at most a tenth of a second of opening before the grasp lets go of the part
# A pad holds a part only by a contact inside its friction cone about the closing axis: the pads' friction is
# 1.0, so 45 degrees. A square grasp meets this within 2.2 degrees (oracle, 2 mm, 12 episodes' 20 grasps); a
# fingertip standing on a board's top while the other pad touches its side, 90 degrees off, is not a pinch
PINCH_CONE = np.radians(45.0)


@dataclass(frozen=True)
class GraspResult:
    """What closing the gripper achieved, as the robot's own signals and the simulator agree."""

    held: int | None  # pybullet body id of the part between both pads, or None on a miss
    width: float  # opening between the pads after closing, m
    left_contacts: tuple[int, ...]
    right_contacts: tuple[int, ...]

    @property
    def missed(self) -> bool:
        return self.held is None


class Gripper:
    def __init__(self, client: int, body: int, step: Callable[[], None], ignore: tuple[int, ...] = ()):
        self.client = client
        self.body = body
        self.step = step
        idx = joint_indices(client, body)
        self.fingers = [idx[n] for n in FINGER_JOINTS]
        self.tcp_link = idx[TCP_FRAME]
        self.ignore = set(ignore)  # bodies a grasp can never be of (the table)
        self.held: int | None = None
        self.shut = False  # the valve's state: closed, the fingers driven together
        self._constraint: int | None = None
        for j in self.fingers:
            pb.changeDynamics(body, j, lateralFriction=1.0, physicsClientId=client)
        # Couple the fingers so they close symmetrically and centre the part, as the real mechanism does.
        gear = pb.createConstraint(
            body,
            self.fingers[0],
            body,
            self.fingers[1],
            pb.JOINT_GEAR,
            [0, 1, 0],
            [0, 0, 0],
            [0, 0, 0],
            physicsClientId=client,
        )
        pb.changeConstraint(gear, gearRatio=-1, maxForce=500, erp=0.5, physicsClientId=client)

    def width(self) -> float:
        states = pb.getJointStates(self.body, self.fingers, physicsClientId=self.client)
        return float(sum(s[0] for s in states))

    def _command(self, target: float) -> None:
        """The valve's command: both fingers driven towards `target` with the cylinder's force, the
        throttled grip closing, line pressure opening."""
        force = FINGER_OPEN_FORCE if target > 0 else FINGER_FORCE
        for j in self.fingers:
            pb.setJointMotorControl2(
                self.body,
                j,
                pb.POSITION_CONTROL,
                targetPosition=target,
                force=force,
                maxVelocity=FINGER_SPEED,
                physicsClientId=self.client,
            )

    def _drive(self, target: float) -> None:
        self._command(target)
        last = self.width()
        for i in range(MAX_ACTUATION_STEPS):
            self.step()
            w = self.width()
            if i > 10 and abs(w - last) < 1e-6:
                break
            last = w

    def _contacts(self, link: int) -> list:
        """A pad's contact points with anything but the gripper itself and the ignored bodies."""
        points = pb.getContactPoints(bodyA=self.body, linkIndexA=link, physicsClientId=self.client)
        return [p for p in points if p[2] != self.body and p[2] not in self.ignore]

    def _touching(self, link: int) -> tuple[int, ...]:
        return _bodies(self._contacts(link))

    def close(self) -> GraspResult:
        if self.held is not None:
            raise RuntimeError("gripper already holds a part; open it first")
        self._drive(0.0)
        self.shut = True  # from here on `clamp` watches the pads (not during the stroke: the closing decides)
        left, right, body = self._pinched()
        if body is not None:
            self._attach(body)
        return GraspResult(self.held, self.width(), left, right)

    def clamp(self) -> bool:
        """Called after physics steps while the valve is shut and nothing is held: where both pads now
        touch one body, it is held from here on. A take-out's fingers closing 2 mm off a seated button's
        centre stop with one pad on its head and the other 4 mm short, since the hole holds the button
        still; lifted clear, the part slides onto the far pad and the two carry it by friction alone,
        which the grasp model, deciding only at the closing, called a miss (bench/solve slot_to_slot at
        2 mm: 5 of 25 take-outs false in truth whose part was then inserted)."""
        if not self.shut or self.held is not None:
            return False
        body = self._pinched()[2]
        if body is not None:
            self._attach(body)
        return body is not None

    def _pinched(self) -> tuple[tuple[int, ...], tuple[int, ...], int | None]:
        """What each pad touches, and the body both squeeze between them (the lowest id where several
        are), or None: the one test of a grasp, at the closing and after it. Touching is not enough: a
        fingertip landed on a part's top and the other pad on its side both touch it, and nothing holds
        it when the arm lifts (bench/solve slot_to_slot at 2 mm, session 45: board3 "held" so)."""
        on_left, on_right = self._contacts(self.fingers[0]), self._contacts(self.fingers[1])
        left, right = _bodies(on_left), _bodies(on_right)
        y = _link_pose(self.client, self.body, self.tcp_link)[:3, 1]  # the left finger opens along +y
        common = [b for b in sorted(set(left) & set(right)) if _squeezes(on_left, b, -y) and _squeezes(on_right, b, y)]
        return left, right, common[0] if common else None

    def _attach(self, body: int) -> None:
        tcp = _link_pose(self.client, self.body, self.tcp_link)
        rel = P.inverse(tcp) @ _base_pose(self.client, body)
        pos, quat = P.to_xyz_quat(rel)
        self._constraint = pb.createConstraint(
            self.body,
            self.tcp_link,
            body,
            -1,
            pb.JOINT_FIXED,
            [0, 0, 0],
            pos,
            [0, 0, 0],
            parentFrameOrientation=quat,
            physicsClientId=self.client,
        )
        pb.changeConstraint(self._constraint, maxForce=GRASP_FORCE_LIMIT, physicsClientId=self.client)
        self.held = body

    def open(self) -> None:
        """The pads leave the part before the grasp does. The constraint stands in for the pads'
        friction, so it holds until neither pad touches the part: let go at the valve's command
        instead, a part whose head the squeezing pads had pressed half a millimetre into (pybullet's
        penetration) is pushed out against the other, still touching pad and walks up it, out of the
        hole it was just set into (bench/solve three seed 7 on posenet: the safety button 4-5 mm
        up and 12 degrees over)."""
        if self._constraint is not None:
            self._command(FINGER_STROKE)
            for _ in range(RELEASE_STEPS):
                if not any(self.held in self._touching(j) for j in self.fingers):
                    break
                self.step()
            pb.removeConstraint(self._constraint, physicsClientId=self.client)
        self._constraint, self.held, self.shut = None, None, False
        self._drive(FINGER_STROKE)

    def reset_open(self) -> None:
        """Fingers fully open at rest; only for building a scene."""
        for j in self.fingers:
            pb.resetJointState(self.body, j, FINGER_STROKE, 0.0, physicsClientId=self.client)
        self.shut = False
        self._command(FINGER_STROKE)


def _bodies(points: list) -> tuple[int, ...]:
    """The bodies a pad's contact points are on, sorted."""
    return tuple(sorted({p[2] for p in points}))


def _squeezes(points: list, body: int, inward: np.ndarray) -> bool:
    """Whether a pad presses on `body` along the closing axis: some contact's normal (pybullet's, on the
    part, towards the pad) within the friction cone of the pad's own closing direction reversed."""
    return any(p[2] == body and float(np.dot(p[7], -inward)) >= np.cos(PINCH_CONE) for p in points)


def _link_pose(client: int, body: int, link: int) -> np.ndarray:
    s = pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
    return P.from_xyz_quat(s[4], s[5])


def _base_pose(client: int, body: int) -> np.ndarray:
    pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    return P.from_xyz_quat(pos, quat)
