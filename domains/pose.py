"""Rigid transforms as 4x4 numpy arrays, the one pose type every package shares.

A plain matrix composes with `@`, inverts with `inverse`, and converts to pybullet's (xyz, quaternion xyzw)
and back here, so no package grows its own quaternion conventions.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def make(xyz=(0.0, 0.0, 0.0), rotation: np.ndarray | None = None) -> np.ndarray:
    """Pose from a translation and a 3x3 rotation (identity if omitted)."""
    t = np.eye(4)
    if rotation is not None:
        t[:3, :3] = rotation
    t[:3, 3] = xyz
    return t


def from_rpy(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Pose from translation and fixed-axis roll, pitch, yaw (R = Rz Ry Rx, as URDF)."""
    return make(xyz, Rotation.from_euler("xyz", rpy).as_matrix())


def from_xyz_quat(xyz, quat_xyzw) -> np.ndarray:
    return make(xyz, Rotation.from_quat(quat_xyzw).as_matrix())


def to_xyz_quat(pose: np.ndarray) -> tuple[list[float], list[float]]:
    """pybullet's (position, quaternion xyzw)."""
    return pose[:3, 3].tolist(), Rotation.from_matrix(pose[:3, :3]).as_quat().tolist()


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def inverse(pose: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    r = pose[:3, :3]
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ pose[:3, 3]
    return out


def rotation_angle(r: np.ndarray) -> float:
    """Angle of a rotation matrix in radians, robust near 0 and pi."""
    return float(np.linalg.norm(Rotation.from_matrix(r).as_rotvec()))


def error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(translation distance in m, rotation angle in rad) between two poses."""
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), rotation_angle(a[:3, :3].T @ b[:3, :3])


def yaw(pose: np.ndarray) -> float:
    """Heading of the pose's x axis in the parent's xy plane."""
    return float(np.arctan2(pose[1, 0], pose[0, 0]))


def stands(pose: np.ndarray) -> bool:
    """Whether an object's pose in a surface frame stands on its foot: its axis within 8 degrees of the
    surface normal, as every standing rest leaves a button and a board lies flat, where a lying button
    is turned 90 degrees. The one test that perception's edge fits and its resting rules tell standing
    and lying readings apart by, kept in one place so they cannot drift apart."""
    return bool(pose[2, 2] >= 0.99)


def describe(pose: np.ndarray) -> str:
    """Short human form for error messages: position in mm and rpy in degrees."""
    rpy = np.degrees(Rotation.from_matrix(pose[:3, :3]).as_euler("xyz"))
    x, y, z = pose[:3, 3] * 1000
    return f"xyz=({x:.1f}, {y:.1f}, {z:.1f}) mm rpy=({rpy[0]:.1f}, {rpy[1]:.1f}, {rpy[2]:.1f}) deg"
