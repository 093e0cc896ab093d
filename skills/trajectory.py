"""Jerk-limited joint trajectories with Ruckig, sampled at the controller rate.

Ruckig's community edition computes point-to-point profiles offline; its intermediate-waypoint mode calls
a cloud service, so paths with several points are chained here as segments that each start and end at
rest. Straight-line Cartesian moves are a one-dimensional jerk-limited profile along the line, mapped to
joints through IK at closely spaced points.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from domains import pose as P

CONTROL_DT = 1.0 / 240.0


@dataclass(frozen=True)
class JointTrajectory:
    """Joint positions and velocities sampled every `dt` seconds, starting at t = 0."""

    positions: np.ndarray  # (N, dof)
    velocities: np.ndarray  # (N, dof)
    dt: float = CONTROL_DT

    @property
    def duration(self) -> float:
        return (len(self.positions) - 1) * self.dt

    def then(self, other: JointTrajectory) -> JointTrajectory:
        return JointTrajectory(
            np.vstack([self.positions, other.positions[1:]]),
            np.vstack([self.velocities, other.velocities[1:]]),
            self.dt,
        )


def point_to_point(
    start,
    goal,
    max_velocity,
    max_acceleration,
    max_jerk,
    dt: float = CONTROL_DT,
) -> JointTrajectory:
    """Time-optimal rest-to-rest profile within per-joint velocity, acceleration and jerk limits."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    dof = len(start)
    otg = Ruckig(dof)
    inp = InputParameter(dof)
    inp.current_position = start.tolist()
    inp.target_position = goal.tolist()
    inp.max_velocity = np.broadcast_to(max_velocity, dof).tolist()
    inp.max_acceleration = np.broadcast_to(max_acceleration, dof).tolist()
    inp.max_jerk = np.broadcast_to(max_jerk, dof).tolist()
    traj = Trajectory(dof)
    result = otg.calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f"Ruckig could not plan from {start} to {goal}: {result}")
    n = max(1, int(np.ceil(traj.duration / dt)))
    pos = np.empty((n + 1, dof))
    vel = np.empty((n + 1, dof))
    for i in range(n + 1):
        p, v, _ = traj.at_time(min(i * dt, traj.duration))
        pos[i], vel[i] = p, v
    pos[-1], vel[-1] = goal, 0.0
    return JointTrajectory(pos, vel, dt)


def linear_profile(length: float, max_speed: float, max_acc: float, max_jerk: float, dt: float = CONTROL_DT):
    """Arc length s(t) along a straight line, jerk-limited from rest to rest."""
    traj = point_to_point([0.0], [length], [max_speed], [max_acc], [max_jerk], dt)
    return traj.positions[:, 0]


def cartesian_line(
    start_pose: np.ndarray,
    goal_pose: np.ndarray,
    q_start,
    solve_ik: Callable[[np.ndarray, np.ndarray], np.ndarray],
    max_speed: float = 0.05,
    max_acc: float = 0.3,
    max_jerk: float = 3.0,
    spacing: float = 0.002,
    dt: float = CONTROL_DT,
) -> JointTrajectory:
    """Tool moves on the straight segment between two poses (orientation slerped), jerk-limited in s.

    IK is solved at knots `spacing` apart and joints are interpolated between them; at 2 mm spacing the
    deviation from the line is far below a micrometre for this arm.
    """
    length = float(np.linalg.norm(goal_pose[:3, 3] - start_pose[:3, 3]))
    angle = P.rotation_angle(start_pose[:3, :3].T @ goal_pose[:3, :3])
    span = max(length, angle * 0.1)  # 10 cm of travel per radian for pure reorientation
    if span < 1e-6:
        q = np.asarray(q_start, float)[None]
        return JointTrajectory(q.copy(), np.zeros_like(q), dt)
    from scipy.spatial.transform import Rotation, Slerp

    slerp = Slerp([0.0, 1.0], Rotation.from_matrix([start_pose[:3, :3], goal_pose[:3, :3]]))
    n_knots = max(2, int(np.ceil(span / spacing)) + 1)
    knots = np.linspace(0.0, 1.0, n_knots)
    qs = [np.asarray(q_start, float)]
    for u in knots[1:]:
        target = P.make(start_pose[:3, 3] + u * (goal_pose[:3, 3] - start_pose[:3, 3]), slerp(u).as_matrix())
        qs.append(solve_ik(target, qs[-1]))
    qs_arr = np.array(qs)
    s = linear_profile(span, max_speed, max_acc, max_jerk, dt) / span
    pos = np.array([[np.interp(u, knots, qs_arr[:, j]) for j in range(qs_arr.shape[1])] for u in s])
    vel = np.gradient(pos, dt, axis=0)
    vel[0] = vel[-1] = 0.0
    return JointTrajectory(pos, vel, dt)
