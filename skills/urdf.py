"""Generator of `skills/robot/a0509.urdf`: the Doosan A0509 with a pneumatic parallel gripper.

The arm's joint table, masses and centres of mass are Doosan's (doosan-robot2 `a0509.urdf`); the
collision shapes are the controller's capsules, which Doosan states in the base frame at q = 0, so
they are moved into each link's frame here with the arm's own forward kinematics. One file is
written and both pybullet and Pinocchio load it, so the two simulators cannot drift apart.

Run `python -m skills.urdf` to regenerate; `tests/test_robot.py` checks the shipped file is current.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skills.robot_model import (
    ARM_JOINTS,
    FINGER_JOINTS,
    FINGER_PAD,
    FINGER_STROKE,
    GRIPPER_BODY,
    TCP_FROM_FLANGE,
    URDF_PATH,
)


@dataclass(frozen=True)
class JointRow:
    """One row of the A0509 joint table (metres, radians)."""

    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    limit: float
    velocity: float
    effort: float


JOINT_TABLE: tuple[JointRow, ...] = (
    JointRow("base_link", "link_1", (0, 0, 0.1555), (0, 0, 0), 6.2832, 3.1416, 194),
    JointRow("link_1", "link_2", (0, 0, 0), (0, -1.571, -1.571), 6.2832, 3.1416, 194),
    JointRow("link_2", "link_3", (0.409, 0, 0), (0, 0, 1.571), 2.7925, 3.1416, 163),
    JointRow("link_3", "link_4", (0, -0.367, 0), (1.571, 0, 0), 6.2832, 6.2832, 50),
    JointRow("link_4", "link_5", (0, 0, 0), (-1.571, 0, 0), 6.2832, 6.2832, 50),
    JointRow("link_5", "link_6", (0, -0.124, 0), (1.571, 0, 0), 6.2832, 6.2832, 50),
)

MASSES = {
    "base_link": 2.198,
    "link_1": 3.715,
    "link_2": 6.837,
    "link_3": 2.769,
    "link_4": 2.679,
    "link_5": 2.051,
    "link_6": 0.773,
}
COMS = {
    "base_link": (0.0, 0.0, 0.06),
    "link_1": (0, 0.0244, -0.0074),
    "link_2": (0.2045, 0, 0.1327),
    "link_3": (0, -0.0051, 0.0330),
    "link_4": (0, 0.0863, -0.0860),
    "link_5": (0, -0.0065, 0.0154),
    "link_6": (0, 0, -0.0517),
}

# Controller capsules in the base frame at q = 0, millimetres: (p0, p1, radius).
CAPSULES_MM: dict[str, list[tuple[tuple[float, float, float], tuple[float, float, float], float]]] = {
    "link_2": [((0, 25, 175), (0, 155, 175), 100), ((0, 140, 250), (0, 140, 520), 60)],
    "link_3": [((0, 15, 555), (0, 170, 555), 90)],
    "link_4": [((0, 0, 650), (0, 170, 940), 60)],
    "link_5": [((0, 0, 885), (0, 0, 1010), 55)],
}
GRIPPER_MASS = 0.45
FINGER_MASS = 0.03


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def link_frames_at_zero() -> dict[str, np.ndarray]:
    """4x4 pose of every arm link in the base frame at q = 0 (all joints rotate about their z)."""
    frames = {"base_link": np.eye(4)}
    for row in JOINT_TABLE:
        t = np.eye(4)
        t[:3, :3] = rpy_matrix(row.rpy)
        t[:3, 3] = row.xyz
        frames[row.child] = frames[row.parent] @ t
    return frames


def _matrix_to_rpy(r: np.ndarray) -> tuple[float, float, float]:
    pitch = float(np.arcsin(-np.clip(r[2, 0], -1, 1)))
    if abs(np.cos(pitch)) < 1e-9:
        return float(np.arctan2(-r[1, 2], r[1, 1])), pitch, 0.0
    return float(np.arctan2(r[2, 1], r[2, 2])), pitch, float(np.arctan2(r[1, 0], r[0, 0]))


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def _capsule_xml(p0: np.ndarray, p1: np.ndarray, radius: float, colour: str, caps: bool = True) -> str:
    """A capsule as cylinder + two spheres, the primitives every URDF parser knows (caps=False: a cylinder)."""
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    z = axis / length
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    mid = (p0 + p1) / 2
    parts = []
    for kind in ("visual", "collision"):
        mat = f'<material name="{colour}"/>' if kind == "visual" else ""
        parts.append(
            f'<{kind}><origin xyz="{_fmt(mid)}" rpy="{_fmt(_matrix_to_rpy(rot))}"/>'
            f'<geometry><cylinder radius="{radius:.6g}" length="{length:.6g}"/></geometry>{mat}</{kind}>'
        )
        for end in (p0, p1) if caps else ():
            parts.append(
                f'<{kind}><origin xyz="{_fmt(end)}" rpy="0 0 0"/>'
                f'<geometry><sphere radius="{radius:.6g}"/></geometry>{mat}</{kind}>'
            )
    return "\n    ".join(parts)


def _box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def _inertial(mass: float, com, diag) -> str:
    return (
        f'<inertial><origin xyz="{_fmt(com)}" rpy="0 0 0"/><mass value="{mass:.6g}"/>'
        f'<inertia ixx="{diag[0]:.6g}" ixy="0" ixz="0" iyy="{diag[1]:.6g}" iyz="0" izz="{diag[2]:.6g}"/>'
        "</inertial>"
    )


def build_urdf() -> str:
    """The URDF text; deterministic so the shipped file can be compared byte for byte."""
    frames = link_frames_at_zero()
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by `python -m skills.urdf`; do not edit by hand. -->",
        '<robot name="a0509">',
        '  <material name="doosan_white"><color rgba="0.92 0.92 0.92 1"/></material>',
        '  <material name="doosan_blue"><color rgba="0.15 0.35 0.65 1"/></material>',
        '  <material name="gripper_grey"><color rgba="0.3 0.3 0.32 1"/></material>',
        '  <material name="pad_black"><color rgba="0.08 0.08 0.08 1"/></material>',
    ]
    # Base and link_1 have no controller capsule: a pedestal cylinder and a shoulder cylinder.
    base_geo = _capsule_xml(np.array([0, 0, 0.0]), np.array([0, 0, 0.12]), 0.075, "doosan_white", caps=False)
    link1_geo = _capsule_xml(np.array([0, 0, -0.035]), np.array([0, 0, 0.0]), 0.07, "doosan_blue", caps=False)
    for name in ["base_link"] + [r.child for r in JOINT_TABLE]:
        inv = np.linalg.inv(frames[name])
        geo = {"base_link": base_geo, "link_1": link1_geo}.get(name, "")
        for p0, p1, r_mm in CAPSULES_MM.get(name, []):
            q0 = (inv @ np.r_[np.array(p0) / 1000, 1])[:3]
            q1 = (inv @ np.r_[np.array(p1) / 1000, 1])[:3]
            geo += "\n    " + _capsule_xml(q0, q1, r_mm / 1000, "doosan_white")
        if name == "link_6":
            geo += "\n    " + _capsule_xml(
                np.array([0, 0, -0.03]), np.array([0, 0, 0.0]), 0.04, "doosan_blue", caps=False
            )
        m = MASSES[name]
        diag = (m * 0.004, m * 0.004, m * 0.003)
        out.append(f'  <link name="{name}">\n    {_inertial(m, COMS[name], diag)}\n    {geo}\n  </link>')
    for i, row in enumerate(JOINT_TABLE, start=1):
        out.append(
            f'  <joint name="{ARM_JOINTS[i - 1]}" type="revolute"><parent link="{row.parent}"/>'
            f'<child link="{row.child}"/><origin xyz="{_fmt(row.xyz)}" rpy="{_fmt(row.rpy)}"/>'
            f'<axis xyz="0 0 1"/><limit lower="{-row.limit}" upper="{row.limit}" '
            f'velocity="{row.velocity}" effort="{row.effort}"/></joint>'
        )
    bx, by, bz = GRIPPER_BODY
    body = f'<origin xyz="0 0 {bz / 2:.6g}" rpy="0 0 0"/><geometry><box size="{_fmt(GRIPPER_BODY)}"/></geometry>'
    gripper_inertia = _box_inertia(GRIPPER_MASS, GRIPPER_BODY)
    out.append(
        f'  <link name="gripper_base">\n    {_inertial(GRIPPER_MASS, (0, 0, bz / 2), gripper_inertia)}'
        f'\n    <visual>{body}<material name="gripper_grey"/></visual>\n    <collision>{body}</collision>\n  </link>'
    )
    out.append(
        '  <joint name="flange_to_gripper" type="fixed"><parent link="link_6"/><child link="gripper_base"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/></joint>'
    )
    px, py, pz = FINGER_PAD
    for name, sign in zip(FINGER_JOINTS, (1, -1), strict=True):
        link = name.replace("_joint", "")
        pad = (
            f'<origin xyz="0 {sign * py / 2:.6g} {pz / 2:.6g}" rpy="0 0 0"/>'
            f'<geometry><box size="{_fmt(FINGER_PAD)}"/></geometry>'
        )
        inertia = _inertial(FINGER_MASS, (0, sign * py / 2, pz / 2), _box_inertia(FINGER_MASS, FINGER_PAD))
        out.append(
            f'  <link name="{link}">\n    {inertia}\n    <visual>{pad}<material name="pad_black"/></visual>'
            f"\n    <collision>{pad}</collision>\n  </link>"
        )
        out.append(
            f'  <joint name="{name}" type="prismatic"><parent link="gripper_base"/><child link="{link}"/>'
            f'<origin xyz="0 0 {bz:.6g}" rpy="0 0 0"/><axis xyz="0 {sign} 0"/>'
            f'<limit lower="0" upper="{FINGER_STROKE:.6g}" velocity="0.2" effort="60"/></joint>'
        )
    out.append(f'  <link name="tcp">\n    {_inertial(1e-5, (0, 0, 0), (1e-9, 1e-9, 1e-9))}\n  </link>')
    out.append(
        '  <joint name="gripper_to_tcp" type="fixed"><parent link="gripper_base"/><child link="tcp"/>'
        f'<origin xyz="0 0 {TCP_FROM_FLANGE:.6g}" rpy="0 0 0"/></joint>'
    )
    out.append("</robot>\n")
    return "\n".join(out)


def write_urdf(path: Path = URDF_PATH) -> Path:
    """Write atomically so a reader never sees half a robot."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(build_urdf())
    tmp.replace(path)
    return path


if __name__ == "__main__":
    print(write_urdf())
