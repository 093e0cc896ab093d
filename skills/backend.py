"""The robot as the skills see it: a `RobotBackend`, whatever is behind it.

Skills (motion, grasping, the behaviour tree's executor) only read joint state, the tool pose and the
wrist wrench, and only send time-stamped joint trajectories and gripper commands; so the same skills
can drive the simulated cell, a recorder that writes what a real controller would be sent, or a real
A0509 behind the same methods. Joint position, velocity and acceleration limits are enforced here, at
the boundary, so no backend can be handed a trajectory a real controller would refuse or fault on.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from domains import atomic
from skills.gripper import GraspResult
from skills.robot_model import ARM_ACCELERATION_LIMIT, ARM_JOINTS
from skills.trajectory import JointTrajectory

# Sampled trajectories meet their limits to within rounding; a real violation is far larger.
LIMIT_TOLERANCE = 0.02


class LimitError(ValueError):
    """A trajectory refused at the backend because it leaves a joint's range or exceeds its speed or
    acceleration limit; the message names the joint, the sample and both values."""


@dataclass(frozen=True)
class JointLimits:
    lower: np.ndarray  # rad
    upper: np.ndarray  # rad
    velocity: np.ndarray  # rad/s
    acceleration: np.ndarray  # rad/s^2

    @classmethod
    def of(cls, kinematics) -> JointLimits:
        n = len(kinematics.lower)
        return cls(
            kinematics.lower.copy(),
            kinematics.upper.copy(),
            kinematics.velocity_limit.copy(),
            np.full(n, ARM_ACCELERATION_LIMIT),
        )

    def check(self, trajectory: JointTrajectory) -> None:
        """Raise LimitError at the first sample that breaks a limit."""
        q, qd = np.asarray(trajectory.positions), np.asarray(trajectory.velocities)
        span = (self.upper - self.lower) * LIMIT_TOLERANCE / 10
        tests = [
            ("position", q, self.lower - span, self.upper + span, "rad"),
            ("velocity", qd, -self.velocity * (1 + LIMIT_TOLERANCE), self.velocity * (1 + LIMIT_TOLERANCE), "rad/s"),
        ]
        if len(qd) > 1:
            qdd = np.diff(qd, axis=0) / trajectory.dt
            bound = self.acceleration * (1 + LIMIT_TOLERANCE)
            tests.append(("acceleration", qdd, -bound, bound, "rad/s^2"))
        for what, values, lo, hi, unit in tests:
            bad = (values < lo) | (values > hi)
            if bad.any():
                i, j = map(int, np.argwhere(bad)[0])
                limit = hi[j] if values[i, j] > hi[j] else lo[j]
                raise LimitError(
                    f"trajectory refused: {ARM_JOINTS[j]} {what} {values[i, j]:.4f} {unit} at sample {i} "
                    f"(t = {i * trajectory.dt:.3f} s) is beyond its limit {limit:.4f} {unit}"
                )


class RobotBackend(Protocol):
    """What skills may ask of and send to a robot."""

    name: str
    limits: JointLimits

    def q(self) -> np.ndarray: ...
    def qd(self) -> np.ndarray: ...
    def tcp_pose(self) -> np.ndarray: ...
    def wrist_wrench(self) -> np.ndarray: ...
    def execute(
        self, trajectory: JointTrajectory, settle_steps: int = 48, monitor: Callable[[int], bool] | None = None
    ) -> int: ...
    def open_gripper(self) -> None: ...
    def close_gripper(self) -> GraspResult: ...
    def gripper_width(self) -> float: ...
    def stop(self) -> None: ...


class PybulletRobot:
    """The simulated A0509 and its gripper behind the backend methods."""

    name = "pybullet"

    def __init__(self, arm, gripper):
        self.arm, self.gripper = arm, gripper
        self.limits = JointLimits.of(arm.kin)

    def q(self) -> np.ndarray:
        return self.arm.q()

    def qd(self) -> np.ndarray:
        return self.arm.qd()

    def tcp_pose(self) -> np.ndarray:
        return self.arm.tcp_pose()

    def wrist_wrench(self) -> np.ndarray:
        return self.arm.wrist_wrench()

    def execute(self, trajectory, settle_steps=48, monitor=None) -> int:
        self.limits.check(trajectory)
        return self.arm.execute(trajectory, settle_steps, monitor)

    def open_gripper(self) -> None:
        self.gripper.open()

    def close_gripper(self) -> GraspResult:
        return self.gripper.close()

    def gripper_width(self) -> float:
        return self.gripper.width()

    def stop(self) -> None:
        """Hold the present joint positions (a controller's protective stop, without the brake)."""
        self.arm.command(self.arm.q())
        for _ in range(24):
            self.arm.step()


RECORD_COLUMNS = ["t", *[f"q{i}" for i in range(1, 7)], *[f"qd{i}" for i in range(1, 7)], "gripper"]


class RecordRobot:
    """A backend that writes what it is sent: every commanded joint sample with its time stamp and the
    gripper valve state, as `trajectory.csv` (format in docs/record_format.md) plus `episode.json`.

    It forwards to the backend it wraps (the simulated cell, or one day the real arm) and records the
    commands as sent, including a guarded move cut short by its monitor (which ends at the last sample
    sent), so the file is exactly the stream a controller would have to replay, tick by tick.
    """

    name = "record"

    def __init__(self, inner: RobotBackend, out: str | Path):
        self.inner, self.out = inner, Path(out)
        self.limits = inner.limits
        self.t = 0.0
        self.dt: float | None = None
        self.valve = 0  # 0 open, 1 closed
        self.rows: list[list[float]] = []
        self.events: list[dict] = []

    def q(self) -> np.ndarray:
        return self.inner.q()

    def qd(self) -> np.ndarray:
        return self.inner.qd()

    def tcp_pose(self) -> np.ndarray:
        return self.inner.tcp_pose()

    def wrist_wrench(self) -> np.ndarray:
        return self.inner.wrist_wrench()

    def _row(self, q, qd) -> None:
        self.rows.append([round(self.t, 6), *map(float, q), *map(float, qd), self.valve])

    def execute(self, trajectory, settle_steps=48, monitor=None) -> int:
        self.limits.check(trajectory)  # refused here too, before anything is recorded
        self.dt = trajectory.dt
        sent: list[int] = []

        def watch(i: int) -> bool:
            sent.append(i)
            return monitor(i) if monitor is not None else False

        ticks = self.inner.execute(trajectory, settle_steps, watch)
        for i in range(len(sent)):
            self._row(trajectory.positions[i], trajectory.velocities[i])
            self.t += trajectory.dt
        # the ticks beyond those sent are the hold at the last sample while the servos settle (a move
        # stopped early by its monitor reports none: the controller holds where it stopped)
        hold = trajectory.positions[-1]
        for _ in range(ticks - len(sent)):
            self._row(hold, np.zeros(len(hold)))
            self.t += trajectory.dt
        self.write()
        return ticks

    def _gripper_event(self, command: str, width: float) -> None:
        self.events.append({"t": round(self.t, 6), "gripper": command, "width_m": round(width, 6)})

    def open_gripper(self) -> None:
        self.valve = 0
        self.inner.open_gripper()
        self._gripper_event("open", self.inner.gripper_width())
        self.write()

    def close_gripper(self) -> GraspResult:
        self.valve = 1
        result = self.inner.close_gripper()
        self._gripper_event("close", result.width)
        self.write()
        return result

    def gripper_width(self) -> float:
        return self.inner.gripper_width()

    def stop(self) -> None:
        self.inner.stop()
        self.events.append({"t": round(self.t, 6), "stop": True})
        self.write()

    def write(self) -> None:
        """Both files, replaced atomically, so a killed episode leaves the last complete state."""
        self.out.mkdir(parents=True, exist_ok=True)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(RECORD_COLUMNS)
        w.writerows(self.rows)
        atomic.write_text(self.out / "trajectory.csv", buf.getvalue())
        meta = {
            "format": "teachcell-record/1",
            "robot": "Doosan A0509",
            "joints": list(ARM_JOINTS),
            "units": {"t": "s", "q": "rad", "qd": "rad/s", "gripper": "0 open, 1 closed (valve command)"},
            "control_period_s": self.dt,
            "samples": len(self.rows),
            "duration_s": round(self.t, 6),
            "limits": {
                "lower_rad": self.limits.lower.tolist(),
                "upper_rad": self.limits.upper.tolist(),
                "velocity_rad_s": self.limits.velocity.tolist(),
                "acceleration_rad_s2": self.limits.acceleration.tolist(),
            },
            "gripper_events": self.events,
        }
        atomic.write_json(self.out / "episode.json", meta)


def read_record(folder: str | Path) -> tuple[np.ndarray, dict]:
    """(samples as an array with RECORD_COLUMNS, episode metadata) from a recorded episode."""
    folder = Path(folder)
    with (folder / "trajectory.csv").open() as f:
        header = next(csv.reader(f))
        if header != RECORD_COLUMNS:
            raise ValueError(f"{folder / 'trajectory.csv'}: columns {header}, expected {RECORD_COLUMNS}")
    rows = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2)
    return rows, json.loads((folder / "episode.json").read_text())
