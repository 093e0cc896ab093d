"""The URDF is the one both simulators load: it must be current, and they must agree on it."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from domains import pose as P
from skills.arm import Arm
from skills.robot_model import FLANGE_FRAME, URDF_PATH
from skills.urdf import build_urdf


def test_shipped_urdf_is_generated_from_the_joint_table():
    assert URDF_PATH.read_text() == build_urdf(), "run `python -m skills.urdf` to regenerate"


def test_urdf_links_and_masses():
    text = URDF_PATH.read_text()
    for name in ["base_link", *(f"link_{i}" for i in range(1, 7)), "finger_left", "finger_right", "tcp"]:
        assert f'<link name="{name}">' in text
    assert '<mass value="6.837"/>' in text and '<mass value="0.773"/>' in text


@pytest.fixture
def bullet_arm(kinematics):
    client = pb.connect(pb.DIRECT)
    body = pb.loadURDF(str(URDF_PATH), useFixedBase=True, physicsClientId=client)
    yield Arm(client, body, kinematics, lambda: pb.stepSimulation(physicsClientId=client))
    pb.disconnect(client)


def test_flange_height_at_zero(kinematics, bullet_arm):
    q0 = np.zeros(6)
    assert kinematics.fk(q0, FLANGE_FRAME)[2, 3] == pytest.approx(1.0555, abs=1e-6)
    bullet_arm.reset(q0)
    assert bullet_arm.link_pose(FLANGE_FRAME)[2, 3] == pytest.approx(1.0555, abs=1e-6)


def test_pybullet_and_pinocchio_forward_kinematics_agree(kinematics, bullet_arm):
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(np.maximum(kinematics.lower, -np.pi), np.minimum(kinematics.upper, np.pi))
        bullet_arm.reset(q)
        for frame in ("link_3", FLANGE_FRAME, "tcp"):
            a = kinematics.fk(q, frame)
            b = bullet_arm.link_pose(frame) if frame != "tcp" else bullet_arm.tcp_pose()
            dp, dr = P.error(a, b)
            assert dp < 1e-6, (frame, q, dp)
            assert dr < 1e-5, (frame, q, dr)
