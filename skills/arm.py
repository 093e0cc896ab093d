"""The arm as the controller sees it: joint state in, position-controlled trajectories out.

Trajectories are streamed at the control rate to pybullet's joint position servos with each joint's
URDF effort limit as its maximum torque, the way a real controller tracks a streamed trajectory; the
arm is never teleported once a scene has been set up.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pybullet as pb

from domains import pose as P
from skills.ik import Kinematics
from skills.robot_model import ARM_JOINTS, FINGER_JOINTS, TCP_FRAME
from skills.trajectory import JointTrajectory

POSITION_GAIN = 0.3
VELOCITY_GAIN = 1.0


def joint_indices(client: int, body: int) -> dict[str, int]:
    """pybullet joint index of every named joint, and of every link under the same name."""
    out = {}
    for j in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, j, physicsClientId=client)
        out[info[1].decode()] = j
        out[info[12].decode()] = j
    return out


class Arm:
    """Joint-space interface to the simulated A0509; `step` advances the world by one control tick."""

    def __init__(self, client: int, body: int, kinematics: Kinematics, step: Callable[[], None]):
        self.client = client
        self.body = body
        self.kin = kinematics
        self.step = step
        idx = joint_indices(client, body)
        self.joints = [idx[n] for n in ARM_JOINTS]
        self.fingers = [idx[n] for n in FINGER_JOINTS]
        self.tcp_link = idx[TCP_FRAME]
        self.links = {name: i for name, i in idx.items() if not name.endswith("joint") and "joint_" not in name}
        self._efforts = kinematics.effort_limit.tolist()
        # The wrist force-torque sensor: the reaction in the flange-to-gripper mount.
        self.wrist_joint = idx["flange_to_gripper"]
        pb.enableJointForceTorqueSensor(body, self.wrist_joint, True, physicsClientId=client)

    def q(self) -> np.ndarray:
        states = pb.getJointStates(self.body, self.joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def qd(self) -> np.ndarray:
        states = pb.getJointStates(self.body, self.joints, physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def reset(self, q) -> None:
        """Place the arm at `q` at rest; only for building a scene, never during a task."""
        for j, v in zip(self.joints, q, strict=True):
            pb.resetJointState(self.body, j, float(v), 0.0, physicsClientId=self.client)
        self.command(q)

    def command(self, q, qd=None) -> None:
        qd = np.zeros(len(self.joints)) if qd is None else qd
        pb.setJointMotorControlArray(
            self.body,
            self.joints,
            pb.POSITION_CONTROL,
            targetPositions=list(map(float, q)),
            targetVelocities=list(map(float, qd)),
            forces=self._efforts,
            positionGains=[POSITION_GAIN] * 6,
            velocityGains=[VELOCITY_GAIN] * 6,
            physicsClientId=self.client,
        )

    def execute(
        self, trajectory: JointTrajectory, settle_steps: int = 48, monitor: Callable[[int], bool] | None = None
    ) -> int:
        """Stream the trajectory, then hold its last point while the servos settle.

        `monitor(i)` is called after each tick and may stop the motion early (a guarded move) by
        returning True; the arm then holds where it is. Returns the number of ticks run.
        """
        for i, (q, qd) in enumerate(zip(trajectory.positions, trajectory.velocities, strict=True)):
            self.command(q, qd)
            self.step()
            if monitor is not None and monitor(i):
                self.command(self.q())
                for _ in range(settle_steps // 2):
                    self.step()
                return i + 1
        for _ in range(settle_steps):
            self.step()
        return len(trajectory.positions) + settle_steps

    def wrist_wrench(self) -> np.ndarray:
        """(Fx, Fy, Fz, Mx, My, Mz) measured in the gripper mount, N and N m."""
        return np.array(pb.getJointState(self.body, self.wrist_joint, physicsClientId=self.client)[2])

    def tcp_pose(self) -> np.ndarray:
        """The tool frame as the simulator has it (the controller's own forward kinematics)."""
        state = pb.getLinkState(self.body, self.tcp_link, computeForwardKinematics=True, physicsClientId=self.client)
        return P.from_xyz_quat(state[4], state[5])

    def link_pose(self, link: str) -> np.ndarray:
        state = pb.getLinkState(self.body, self.links[link], computeForwardKinematics=True, physicsClientId=self.client)
        return P.from_xyz_quat(state[4], state[5])
