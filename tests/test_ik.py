"""IK reaches the poses a top-down task needs, and refuses the ones it cannot reach."""

from __future__ import annotations

import numpy as np
import pytest

from domains import pose as P
from skills.ik import UnreachableError

Q_READY = np.array([0.0, 0.3, 1.8, 0.0, 1.0, 0.0])


def random_table_poses(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        xyz = [rng.uniform(0.3, 0.6), rng.uniform(-0.25, 0.25), rng.uniform(0.02, 0.25)]
        tilt = P.rot_x(rng.uniform(-0.3, 0.3)) @ P.from_rpy(rpy=(0, rng.uniform(-0.3, 0.3), 0))[:3, :3]
        yield P.make(xyz, P.rot_z(rng.uniform(-np.pi, np.pi)) @ P.rot_x(np.pi) @ tilt)


def test_ik_reaches_random_poses_over_the_table(kinematics):
    reached = 0
    rng = np.random.default_rng(1)
    for target in random_table_poses(100, seed=3):
        try:
            sol = kinematics.solve(target, Q_READY, rng=rng)
        except UnreachableError:
            continue
        dp, dr = P.error(kinematics.fk(sol.q), target)
        if dp <= 1e-3 and dr <= np.radians(0.5):
            reached += 1
        assert np.all(sol.q >= kinematics.lower - 1e-9) and np.all(sol.q <= kinematics.upper + 1e-9)
    assert reached >= 98


def test_ik_prefers_the_nearest_solution(kinematics):
    target = kinematics.fk(Q_READY + 0.05)
    sol = kinematics.solve(target, Q_READY)
    assert np.max(np.abs(sol.q - (Q_READY + 0.05))) < 1e-3


def test_unreachable_pose_names_the_target(kinematics):
    far = P.make((1.5, 0.0, 0.1), P.rot_x(np.pi))
    with pytest.raises(UnreachableError, match=r"far-away at xyz=\(1500\.0.*unreachable"):
        kinematics.solve(far, Q_READY, name="far-away")
