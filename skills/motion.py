"""Moves the tool to poses: IK, a jerk-limited trajectory, a collision check, execution, and a check of
where it ended.

Every move is planned and checked completely before the arm stirs, so an unreachable or colliding
target leaves the robot where it was; a transit whose direct joint path would hit something is routed
over a transit height instead (up, across, down), and refused, naming the link and the body, when that
route collides too. Every executed move is measured afterwards, so a move that did not arrive is
reported with its error instead of being assumed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from domains import pose as P
from skills.backend import RobotBackend
from skills.ik import Kinematics
from skills.robot_model import ARM_ACCELERATION_LIMIT, ARM_JERK_LIMIT, ARM_SPEED_SCALE
from skills.trajectory import JointTrajectory, cartesian_line, point_to_point

POSITION_TOLERANCE = 0.001  # m, where a finished move must put the tcp
ROTATION_TOLERANCE = np.radians(0.5)
GUARD_FORCE = 45.0  # N beyond the static load: above a good insertion (14-32 N measured), below the 60 N grasp
TRANSIT_HEIGHT = 0.20  # m above the table: clear of boards, buttons and a held part

# check(trajectory, linear) -> a collision description, or None when the trajectory is clear
Check = Callable[[JointTrajectory, bool], object | None]


class CollisionError(ValueError):
    """A move refused before it started because it would hit something; the message names both."""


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
    def __init__(
        self, robot: RobotBackend, kinematics: Kinematics, seed: int = 0, speed_scale: float = ARM_SPEED_SCALE
    ):
        self.robot = robot  # every read and every command goes through the backend
        self.kin = kinematics
        self.rng = np.random.default_rng(seed)
        self.speed_scale = speed_scale
        self.routed = 0  # transits that went over the transit height to avoid a collision

    def _ik(self, target: np.ndarray, q_ref: np.ndarray, name: str) -> np.ndarray:
        return self.kin.solve(target, q_ref, rng=self.rng, name=name).q

    def _p2p(self, q0, q1) -> JointTrajectory:
        return point_to_point(
            q0, q1, self.kin.velocity_limit * self.speed_scale, ARM_ACCELERATION_LIMIT, ARM_JERK_LIMIT
        )

    def plan_joint(self, target: np.ndarray, name: str = "target", q_start=None) -> JointTrajectory:
        q0 = self.robot.q() if q_start is None else np.asarray(q_start, float)
        return self._p2p(q0, self._ik(target, q0, name))

    def plan_linear(
        self, target: np.ndarray, name: str = "target", speed: float = 0.05, q_start=None
    ) -> JointTrajectory:
        q0 = self.robot.q() if q_start is None else np.asarray(q_start, float)
        start = self.kin.fk(q0)

        def step_ik(pose: np.ndarray, q_prev: np.ndarray) -> np.ndarray:
            q = self.kin.solve(pose, q_prev, seeds=1, name=name).q
            if np.max(np.abs(q - q_prev)) > 0.2:
                raise ValueError(f"{name}: straight line from {P.describe(start)} passes a singularity")
            return q

        return cartesian_line(start, target, q0, step_ik, max_speed=speed)

    def plan_transit(self, target: np.ndarray, name: str) -> list[JointTrajectory]:
        """Up to the transit height, across in joint space, down onto the target."""
        here = self.kin.fk(self.robot.q())
        up = P.make((here[0, 3], here[1, 3], max(TRANSIT_HEIGHT, here[2, 3])), here[:3, :3])
        over = P.make((target[0, 3], target[1, 3], max(TRANSIT_HEIGHT, target[2, 3])), target[:3, :3])
        rise = self.plan_linear(up, f"{name} (rise)", speed=0.1)
        across = self.plan_joint(over, f"{name} (across)", q_start=rise.positions[-1])
        down = self.plan_linear(target, f"{name} (descend)", speed=0.1, q_start=across.positions[-1])
        return [rise, across, down]

    def run(
        self, trajectory: JointTrajectory, target: np.ndarray, name: str, monitor: Callable[[int], bool] | None = None
    ) -> MoveResult:
        ticks = self.robot.execute(trajectory, monitor=monitor)
        reached = self.robot.tcp_pose()
        dp, dr = P.error(reached, target)
        stopped = monitor is not None and ticks < len(trajectory.positions)
        return MoveResult(name, target, reached, dp, dr, ticks * trajectory.dt, stopped)

    def move_to(self, target: np.ndarray, name: str = "target", check: Check | None = None) -> MoveResult:
        """Joint-space move; raises UnreachableError or CollisionError before moving."""
        direct = self.plan_joint(target, name)
        hit = check(direct, False) if check else None
        if hit is None:
            return self.run(direct, target, name)
        route = self._detour(target, name, hit, check)
        return self.run(_hold(route[-1]), target, name)

    def _detour(self, target: np.ndarray, name: str, hit, check: Check) -> list[JointTrajectory]:
        """Fly over the transit height instead of a colliding direct path; refuse if that collides too."""
        route = self.plan_transit(target, name)
        for part, linear in zip(route, (True, False, True), strict=True):
            again = check(part, linear)
            if again is not None:
                raise CollisionError(f"{name} refused: {hit}; over the transit height: {again}")
        self.routed += 1
        for part in route:
            self.robot.execute(part)
        return route

    def move_linear(
        self,
        target: np.ndarray,
        name: str = "target",
        speed: float = 0.05,
        monitor: Callable[[int], bool] | None = None,
        check: Check | None = None,
    ) -> MoveResult:
        """Straight-line tool move (approach, insertion, retreat)."""
        traj = self.plan_linear(target, name, speed)
        hit = check(traj, True) if check else None
        if hit is not None:
            raise CollisionError(f"{name} refused: {hit}")
        return self.run(traj, target, name, monitor)

    def move_guarded(
        self,
        target: np.ndarray,
        name: str,
        force_limit: float = GUARD_FORCE,
        speed: float = 0.02,
        check: Check | None = None,
    ) -> tuple[MoveResult, float]:
        """Straight-line move that stops when the wrist feels more than `force_limit` newtons beyond
        what it felt at the start (the gripper's and the part's weight): a force-limited descent.
        Returns the move and the largest force change felt."""
        base = self.robot.wrist_wrench()[:3]
        peak = [0.0]

        def monitor(_: int) -> bool:
            felt = float(np.linalg.norm(self.robot.wrist_wrench()[:3] - base))
            peak[0] = max(peak[0], felt)
            return felt > force_limit

        return self.move_linear(target, name, speed, monitor, check), peak[0]

    def move_joints(self, q_goal, name: str = "joint target", check: Check | None = None) -> MoveResult:
        """Joint-space move to a named configuration (home, perceive pose)."""
        q_goal = np.asarray(q_goal, float)
        traj = self._p2p(self.robot.q(), q_goal)
        hit = check(traj, False) if check else None
        if hit is not None:
            self._detour(self.kin.fk(q_goal), name, hit, check)
            traj = self._p2p(self.robot.q(), q_goal)
        return self.run(traj, self.kin.fk(q_goal), name)


def _hold(trajectory: JointTrajectory) -> JointTrajectory:
    """A zero-length trajectory at the end of another: 'stay and settle', to measure where it ended."""
    return JointTrajectory(trajectory.positions[-1:], np.zeros_like(trajectory.positions[-1:]), trajectory.dt)
