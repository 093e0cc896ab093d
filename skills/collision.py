"""Checking a trajectory against the world before it runs.

The check runs in the pybullet client of the arm it is given, which in the cell is the robot's world
model (`skills/world_model.py`: the fixed cell and what was perceived, never the simulator's bodies):
its state is saved, the arm (and the part it holds, carried at its current grasp) is placed at
configurations sampled every 10 ms along the trajectory, distances to every other body are queried
with a 5 mm margin, and the saved state is restored exactly. Nothing is
ever filtered out to make a motion pass, except pairs that touch by design: the robot's base on the
table, the fingers around the part they hold, and - for the taught straight-line approach and retreat
moves - the part being approached and whatever it sits in or on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from domains import pose as P
from skills.arm import Arm
from skills.trajectory import JointTrajectory

MARGIN = 0.005  # m
SAMPLE_PERIOD = 0.010  # s
FIXED_CONTACT_LINKS = ("base_link", "link_1")  # stand on the table by construction


@dataclass(frozen=True)
class Collision:
    time: float  # s into the trajectory
    link: str  # robot link, or "held <part>"
    body: str  # the world body it would come within the margin of
    distance: float  # m (negative: penetration)

    def __str__(self) -> str:
        return (
            f"{self.link} would come within {self.distance * 1000:.1f} mm of {self.body} "
            f"{self.time:.2f} s into the motion (margin {MARGIN * 1000:.0f} mm)"
        )


class CollisionChecker:
    def __init__(self, arm: Arm, bodies: dict[str, int], table: str = "table"):
        self.arm = arm
        self.client = arm.client
        self.bodies = dict(bodies)  # name -> body id of every obstacle (robot excluded)
        self.table = table
        self.link_names = {i: n for n, i in arm.links.items()}
        self.link_names[-1] = "base_link"

    def check(
        self,
        trajectory: JointTrajectory,
        held: int | None = None,
        allowed: frozenset[str] = frozenset(),
        held_allowed: frozenset[str] = frozenset(),
    ) -> Collision | None:
        """First sample of `trajectory` that comes within MARGIN of an obstacle, or None.

        `allowed`: bodies the robot may touch on this move (the approached part and its support);
        `held_allowed`: bodies the held part may touch (what it is lifted off or inserted into).
        """
        c = self.client
        state = pb.saveState(physicsClientId=c)
        try:
            grip = None
            if held is not None:
                grip = P.inverse(self.arm.tcp_pose()) @ _base_pose(c, held)
            every = max(1, int(round(SAMPLE_PERIOD / trajectory.dt)))
            indices = list(range(0, len(trajectory.positions), every))
            if indices[-1] != len(trajectory.positions) - 1:
                indices.append(len(trajectory.positions) - 1)
            for i in indices:
                for j, v in zip(self.arm.joints, trajectory.positions[i], strict=True):
                    pb.resetJointState(self.arm.body, j, float(v), physicsClientId=c)
                if grip is not None:
                    pos, quat = P.to_xyz_quat(self.arm.tcp_pose() @ grip)
                    pb.resetBasePositionAndOrientation(held, pos, quat, physicsClientId=c)
                hit = self._closest(held, allowed, held_allowed)
                if hit is not None:
                    link, body, dist = hit
                    return Collision(i * trajectory.dt, link, body, dist)
            return None
        finally:
            pb.restoreState(state, physicsClientId=c)
            pb.removeState(state, physicsClientId=c)

    def _closest(self, held, allowed, held_allowed):
        c = self.client
        for name, body in self.bodies.items():
            if body == held:
                continue
            if name not in allowed:
                for p in pb.getClosestPoints(self.arm.body, body, MARGIN, physicsClientId=c):
                    link = self.link_names.get(p[3], str(p[3]))
                    if name == self.table and link in FIXED_CONTACT_LINKS:
                        continue
                    return link, name, p[8]
            if held is not None and name not in held_allowed:
                for p in pb.getClosestPoints(held, body, MARGIN, physicsClientId=c):
                    return f"held {self._name(held)}", name, p[8]
        return None

    def _name(self, body: int) -> str:
        return next((n for n, b in self.bodies.items() if b == body), str(body))


def _base_pose(client: int, body: int) -> np.ndarray:
    pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    return P.from_xyz_quat(pos, quat)
