"""Inverse kinematics of the A0509 `tcp` with Pinocchio: damped least squares from several seeds.

Damped least squares stays well-behaved near the wrist singularity that top-down grasps sit close to;
several seeds (the current configuration first) find a solution where one start would stall, and the
solution nearest the current configuration is kept so the arm never flips its elbow or wrist needlessly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from domains import pose as P
from skills.robot_model import FINGER_JOINTS, TCP_FRAME, URDF_PATH

POSITION_TOLERANCE = 1e-5  # m
ROTATION_TOLERANCE = 1e-4  # rad


class UnreachableError(ValueError):
    """A target pose no IK seed could reach; the message names the target and the best error."""


@dataclass(frozen=True)
class IKSolution:
    q: np.ndarray
    position_error: float  # m
    rotation_error: float  # rad
    iterations: int


class Kinematics:
    """The arm model (fingers locked) and its forward and inverse kinematics."""

    def __init__(self, urdf_path=URDF_PATH, frame: str = TCP_FRAME):
        full = pin.buildModelFromUrdf(str(urdf_path))
        locked = [full.getJointId(name) for name in FINGER_JOINTS]
        self.model = pin.buildReducedModel(full, locked, pin.neutral(full))
        self.data = self.model.createData()
        self.frame = frame
        self.frame_id = self.model.getFrameId(frame)
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.velocity_limit = self.model.velocityLimit.copy()
        self.effort_limit = self.model.effortLimit.copy()

    @property
    def dof(self) -> int:
        return self.model.nq

    def fk(self, q, frame: str | None = None) -> np.ndarray:
        fid = self.frame_id if frame is None else self.model.getFrameId(frame)
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[fid].homogeneous.copy()

    def gravity(self, q) -> np.ndarray:
        """Joint torques that hold the arm still against gravity (RNEA with zero velocity)."""
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float)).copy()

    def _dls(self, target: pin.SE3, q0: np.ndarray, max_iter: int, damping: float) -> IKSolution:
        q = q0.copy()
        for it in range(max_iter):
            pin.framesForwardKinematics(self.model, self.data, q)
            current = self.data.oMf[self.frame_id]
            err = pin.log6(current.actInv(target)).vector
            if np.linalg.norm(err[:3]) < POSITION_TOLERANCE and np.linalg.norm(err[3:]) < ROTATION_TOLERANCE:
                return IKSolution(q, float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:])), it)
            J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, pin.LOCAL)
            dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), err)
            step = np.linalg.norm(dq)
            if step > 0.5:
                dq *= 0.5 / step
            q = np.clip(pin.integrate(self.model, q, dq), self.lower, self.upper)
        pin.framesForwardKinematics(self.model, self.data, q)
        err = pin.log6(self.data.oMf[self.frame_id].actInv(target)).vector
        return IKSolution(q, float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:])), max_iter)

    def _nearest_equivalent(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Shift each joint by whole turns toward the reference, staying within limits."""
        out = q.copy()
        for i in range(len(q)):
            k = np.round((reference[i] - q[i]) / (2 * np.pi))
            for cand in (q[i] + 2 * np.pi * k, q[i] + 2 * np.pi * (k - 1), q[i] + 2 * np.pi * (k + 1)):
                if self.lower[i] <= cand <= self.upper[i] and abs(cand - reference[i]) < abs(out[i] - reference[i]):
                    out[i] = cand
        return out

    def solve(
        self,
        target: np.ndarray,
        q_current,
        seeds: int = 8,
        rng: np.random.Generator | None = None,
        name: str = "target",
        max_iter: int = 150,
        damping: float = 1e-3,
    ) -> IKSolution:
        """Joint angles that put the frame at `target`, nearest to `q_current`; raises UnreachableError."""
        q_current = np.asarray(q_current, dtype=float)
        rng = rng if rng is not None else np.random.default_rng(0)
        goal = pin.SE3(target[:3, :3].copy(), target[:3, 3].copy())
        starts = [q_current]
        span = np.minimum(self.upper, np.pi) - np.maximum(self.lower, -np.pi)
        for _ in range(seeds - 1):
            starts.append(np.maximum(self.lower, -np.pi) + rng.random(self.dof) * span)
        best: IKSolution | None = None
        found: list[IKSolution] = []
        for start in starts:
            sol = self._dls(goal, start, max_iter, damping)
            ok = sol.position_error < 1e-4 and sol.rotation_error < 1e-3
            if ok:
                q = self._nearest_equivalent(sol.q, q_current)
                found.append(IKSolution(q, sol.position_error, sol.rotation_error, sol.iterations))
                if start is q_current and np.linalg.norm(q - q_current) < 0.5:
                    break  # the local solution is the natural continuation of the motion
            if best is None or sol.position_error + 0.1 * sol.rotation_error < (
                best.position_error + 0.1 * best.rotation_error
            ):
                best = sol
        if not found:
            assert best is not None
            raise UnreachableError(
                f"{name} at {P.describe(target)} is unreachable for the A0509 tcp: best IK error "
                f"{best.position_error * 1000:.1f} mm / {np.degrees(best.rotation_error):.1f} deg "
                f"over {len(starts)} seeds (reach is 0.900 m from the shoulder)"
            )
        return min(found, key=lambda s: float(np.linalg.norm(s.q - q_current)))
