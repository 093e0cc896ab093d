"""The robot's own picture of the cell, which every motion is checked against before it runs.

A real cell's collision checker cannot see the simulator. It knows the fixed cell from its calibration
(the table, the camera housing, its own arm) and everything else only as perceived: the parts and
boards where the last perception put them, and the part in the hand where the grasp put it. This
model is that picture, kept in a pybullet client of its own, with the same collision geometry as the
simulated bodies (`skills/shapes.py`). Whatever perception missed or misread is missing or misplaced
here too, so the arm may then meet it in the simulation and the failure is honest: a look-alike read as
the part is gone down on, an object nobody perceived is not avoided.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pybullet as pb

from domains import pose as P
from skills.arm import Arm
from skills.collision import Collision, CollisionChecker
from skills.ik import Kinematics
from skills.robot_model import URDF_PATH
from skills.shapes import camera_housing, collision_shape
from skills.trajectory import JointTrajectory

PARKED = (0.0, 0.0, -50.0)  # m: where bodies of the model that nothing is perceived as wait, out of reach


class WorldModel:
    """`sync` it with the robot's signals and the belief before each motion; `check` a trajectory."""

    def __init__(self, kinematics: Kinematics, table_size, table_centre, camera_pose: np.ndarray):
        self.client = pb.connect(pb.DIRECT)
        c = self.client
        self.robot = pb.loadURDF(str(URDF_PATH), [0, 0, 0], useFixedBase=True, physicsClientId=c)
        self.arm = Arm(c, self.robot, kinematics, step=lambda: None)  # never stepped: a model, not a world
        sx, sy, sz = table_size
        table = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2], physicsClientId=c)
        self.fixed = {
            "table": pb.createMultiBody(0, table, -1, [table_centre[0], table_centre[1], -sz / 2], physicsClientId=c),
            "camera": camera_housing(c, camera_pose),
        }
        self._pool: dict[str, list[int]] = {}  # geometry name -> bodies built for it (shapes are reused)
        self.objects: dict[str, tuple[str, np.ndarray]] = {}  # name -> (geometry, pose) as last synced
        self.held: str | None = None
        self.checker = CollisionChecker(self.arm, dict(self.fixed))

    def sync(
        self,
        q: np.ndarray,
        finger_width: float,
        objects: Mapping[str, tuple[str, np.ndarray]],
        held: str | None = None,
    ) -> None:
        """Put the model's arm at the robot's joint angles and finger width and each object (name ->
        (geometry, world pose)) where it is believed to be, `held` among them in the hand (the
        executor places it from the grasp); bodies nothing is believed to be are parked out of reach."""
        c = self.client
        for j, v in zip(self.arm.joints, q, strict=True):
            pb.resetJointState(self.robot, j, float(v), physicsClientId=c)
        for j in self.arm.fingers:
            pb.resetJointState(self.robot, j, finger_width / 2, physicsClientId=c)
        objects = dict(objects)
        self.held = held if held in objects else None
        used: dict[str, int] = {}
        bodies = dict(self.fixed)
        for name, (geometry, pose) in objects.items():
            pool = self._pool.setdefault(geometry, [])
            k = used.get(geometry, 0)
            used[geometry] = k + 1
            if k == len(pool):
                pool.append(pb.createMultiBody(0, collision_shape(c, geometry), -1, PARKED, physicsClientId=c))
            pos, quat = P.to_xyz_quat(pose)
            pb.resetBasePositionAndOrientation(pool[k], pos, quat, physicsClientId=c)
            bodies[name] = pool[k]
        for geometry, pool in self._pool.items():
            for body in pool[used.get(geometry, 0) :]:
                pb.resetBasePositionAndOrientation(body, PARKED, (0, 0, 0, 1), physicsClientId=c)
        self.objects = objects
        self.checker.bodies = bodies

    def check(
        self,
        trajectory: JointTrajectory,
        allowed: frozenset[str] = frozenset(),
        held_allowed: frozenset[str] = frozenset(),
    ) -> Collision | None:
        """The first sample of `trajectory` that comes within the margin of anything believed to be
        there (see CollisionChecker.check), the held part carried along."""
        held = None if self.held is None else self.checker.bodies[self.held]
        return self.checker.check(trajectory, held, allowed, held_allowed)

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None
