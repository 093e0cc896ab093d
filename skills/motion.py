"""Moves the tool to poses: IK, a jerk-limited trajectory, execution, and a check of where it ended.

Every move is planned completely before the arm stirs, so an unreachable target leaves the robot
where it was; every executed move is measured afterwards, so a move that did not arrive is reported
with its error instead of being assumed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from domains import pose as P
from skills.arm import Arm
from skills.ik import Kinematics
from skills.robot_model import ARM_ACCELERATION_LIMIT, ARM_JERK_LIMIT, ARM_SPEED_SCALE
from skills.trajectory import JointTrajectory, cartesian_line, point_to_point

POSITION_TOLERANCE = 0.001  # m, where a finished move must put the tcp
ROTATION_TOLERANCE = np.radians(0.5)
GUARD_FORCE = 45.0  # N beyond the static load: above a good insertion (14-32 N measured), below the 60 N grasp


@dataclass(frozen=True)
class MoveResult:
    name: str
    target: np.ndarray
    reached: np.ndarray
    position_error: float  # m
    rotation_error: float  # rad
    duration: float  # s of simulated motion
    stopped_early: bool = False

    @property
    def ok(self) -> bool:
        return self.position_error <= POSITION_TOLERANCE and self.rotation_error <= ROTATION_TOLERANCE


class Motion:
    def __init__(self, arm: Arm, kinematics: Kinematics, seed: int = 0, speed_scale: float = ARM_SPEED_SCALE):
        self.arm = arm
        self.kin = kinematics
        self.rng = np.random.default_rng(seed)
        self.speed_scale = speed_scale

    def _ik(self, target: np.ndarray, q_ref: np.ndarray, name: str) -> np.ndarray:
        return self.kin.solve(target, q_ref, rng=self.rng, name=name).q

    def plan_joint(self, target: np.ndarray, name: str = "target") -> JointTrajectory:
        q0 = self.arm.q()
        q1 = self._ik(target, q0, name)
        return point_to_point(
            q0, q1, self.kin.velocity_limit * self.speed_scale, ARM_ACCELERATION_LIMIT, ARM_JERK_LIMIT
        )

    def plan_linear(self, target: np.ndarray, name: str = "target", speed: float = 0.05) -> JointTrajectory:
        q0 = self.arm.q()
        start = self.kin.fk(q0)

        def step_ik(pose: np.ndarray, q_prev: np.ndarray) -> np.ndarray:
            q = self.kin.solve(pose, q_prev, seeds=1, name=name).q
            if np.max(np.abs(q - q_prev)) > 0.2:
                raise ValueError(f"{name}: straight line from {P.describe(start)} passes a singularity")
            return q

        return cartesian_line(start, target, q0, step_ik, max_speed=speed)

    def run(
        self, trajectory: JointTrajectory, target: np.ndarray, name: str, monitor: Callable[[int], bool] | None = None
    ) -> MoveResult:
        ticks = self.arm.execute(trajectory, monitor=monitor)
        reached = self.arm.tcp_pose()
        dp, dr = P.error(reached, target)
        stopped = monitor is not None and ticks < len(trajectory.positions)
        return MoveResult(name, target, reached, dp, dr, ticks * trajectory.dt, stopped)

    def move_to(self, target: np.ndarray, name: str = "target") -> MoveResult:
        """Joint-space move; raises UnreachableError before moving if IK has no solution."""
        return self.run(self.plan_joint(target, name), target, name)

    def move_linear(
        self,
        target: np.ndarray,
        name: str = "target",
        speed: float = 0.05,
        monitor: Callable[[int], bool] | None = None,
    ) -> MoveResult:
        """Straight-line tool move (approach, insertion, retreat)."""
        return self.run(self.plan_linear(target, name, speed), target, name, monitor)

    def move_guarded(
        self, target: np.ndarray, name: str, force_limit: float = GUARD_FORCE, speed: float = 0.02
    ) -> tuple[MoveResult, float]:
        """Straight-line move that stops when the wrist feels more than `force_limit` newtons beyond
        what it felt at the start (the gripper's and the part's weight): a force-limited descent.
        Returns the move and the largest force change felt."""
        base = self.arm.wrist_wrench()[:3]
        peak = [0.0]

        def monitor(_: int) -> bool:
            felt = float(np.linalg.norm(self.arm.wrist_wrench()[:3] - base))
            peak[0] = max(peak[0], felt)
            return felt > force_limit

        return self.move_linear(target, name, speed, monitor), peak[0]

    def move_joints(self, q_goal, name: str = "joint target") -> MoveResult:
        """Joint-space move to a named configuration (home, perceive pose)."""
        q_goal = np.asarray(q_goal, float)
        traj = point_to_point(
            self.arm.q(), q_goal, self.kin.velocity_limit * self.speed_scale, ARM_ACCELERATION_LIMIT, ARM_JERK_LIMIT
        )
        return self.run(traj, self.kin.fk(q_goal), name)
