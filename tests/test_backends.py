"""One conformance test per backend kind, run over every backend: what skills and perception rely on."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from app.cell import Cell
from app.scene import SceneSpec
from perception.camera_backend import CameraError, FilesCamera
from perception.scene import MIN_HELD_WIDTH
from skills.backend import RECORD_COLUMNS, LimitError, read_record
from skills.robot_model import FINGER_STROKE
from skills.trajectory import JointTrajectory, point_to_point


@pytest.fixture(scope="module")
def empty_cell():
    with Cell(SceneSpec(seed=0, placements=())) as cell:
        yield cell


ROBOTS = ["pybullet", "record"]


@pytest.mark.parametrize("kind", ROBOTS)
def test_robot_backend_conformance(kind, tmp_path):
    with Cell(SceneSpec(seed=0, placements=())) as cell:
        robot = cell.record_robot(tmp_path / "episode") if kind == "record" else cell.backend
        assert robot.name == kind
        q0 = robot.q()
        assert q0.shape == (6,) and np.all(q0 >= robot.limits.lower) and np.all(q0 <= robot.limits.upper)
        assert np.linalg.norm(robot.tcp_pose()[:3, 3] - cell.kin.fk(q0)[:3, 3]) < 1e-3
        assert robot.wrist_wrench().shape == (6,)

        # A jerk-limited move arrives where it was sent.
        goal = q0 + np.array([0.2, -0.1, 0.1, 0.0, 0.15, -0.2])
        traj = point_to_point(q0, goal, robot.limits.velocity * 0.5, 2.0, 20.0)
        ticks = robot.execute(traj)
        assert ticks >= len(traj.positions)
        assert np.max(np.abs(robot.q() - goal)) < 0.01

        # Trajectories a controller would refuse are refused at the backend, before anything moves.
        here = robot.q()
        n = 50
        fast = np.linspace(here, here + [0, 0, 0, 0, 0, 2.0], n)
        speed = np.gradient(fast, traj.dt, axis=0)
        with pytest.raises(LimitError, match="velocity"):
            robot.execute(JointTrajectory(fast, speed, traj.dt))
        beyond = here.copy()
        beyond[1] = robot.limits.upper[1] + 0.3
        with pytest.raises(LimitError, match="position"):
            robot.execute(JointTrajectory(np.array([here, beyond]), np.zeros((2, 6)), traj.dt))
        jolt = np.zeros((3, 6))
        jolt[1, 0] = robot.limits.acceleration[0] * traj.dt * 3  # three times the acceleration limit
        with pytest.raises(LimitError, match="acceleration"):
            robot.execute(JointTrajectory(np.array([here] * 3), jolt, traj.dt))
        assert np.max(np.abs(robot.q() - here)) < 1e-3

        # The gripper: open is its full stroke, closing on air is a miss.
        robot.open_gripper()
        assert robot.gripper_width() == pytest.approx(2 * FINGER_STROKE, abs=1e-3)
        grasp = robot.close_gripper()
        assert grasp.missed and grasp.width < MIN_HELD_WIDTH
        robot.open_gripper()

        robot.stop()
        held = robot.q()
        cell.wait(0.2)
        assert np.max(np.abs(robot.q() - held)) < 2e-3

    if kind == "record":
        rows, meta = read_record(tmp_path / "episode")
        assert rows.shape[1] == len(RECORD_COLUMNS)
        assert len(rows) == ticks == meta["samples"]  # only the accepted move was sent
        assert np.all(np.diff(rows[:, 0]) > 0)
        assert np.allclose(rows[len(traj.positions) - 1, 1:7], goal, atol=1e-9)
        assert meta["control_period_s"] == pytest.approx(traj.dt)
        assert [e["gripper"] for e in meta["gripper_events"] if "gripper" in e] == ["open", "close", "open"]
        assert meta["gripper_events"][-1] == {"t": meta["duration_s"], "stop": True}


def _write_frames(cell, folder, n=2):
    folder.mkdir()
    for i in range(n):
        cell.wait(0.05)
        cv2.imwrite(str(folder / f"{i:03d}.png"), cv2.cvtColor(cell.render().rgb, cv2.COLOR_RGB2BGR))
    k = cell.scene.camera.intrinsics
    calib = folder.parent / "calibration.json"
    calib.write_text(json.dumps({"K": k.K.tolist(), "D": [0.0] * 5, "width": k.width, "height": k.height}))
    return calib


@pytest.mark.parametrize("kind", ["pybullet", "files"])
def test_camera_backend_conformance(kind, tmp_path, empty_cell):
    if kind == "files":
        calib = _write_frames(empty_cell, tmp_path / "frames")
        camera = FilesCamera(tmp_path / "frames", calib)
    else:
        camera = empty_cell.camera()
    assert camera.name == kind
    frames = []
    for _ in range(2):
        frames.append(camera.frame())
        empty_cell.wait(0.05)
    k = camera.intrinsics
    for f in frames:
        assert f.rgb.shape == (k.height, k.width, 3) and f.rgb.dtype == np.uint8
        assert np.array_equal(f.intrinsics.K, k.K) and len(f.distortion) >= 4
        assert f.rgb.std() > 5  # an actual picture of the cell, not a blank
    assert frames[1].timestamp >= frames[0].timestamp
    if kind == "files":
        with pytest.raises(CameraError, match="no more frames"):
            camera.frame()


def test_files_camera_refuses_bad_input_in_one_line(tmp_path, empty_cell):
    calib = _write_frames(empty_cell, tmp_path / "frames", n=1)
    with pytest.raises(CameraError, match="no such folder"):
        FilesCamera(tmp_path / "nowhere", calib)
    (tmp_path / "empty").mkdir()
    with pytest.raises(CameraError, match="no images"):
        FilesCamera(tmp_path / "empty", calib)
    cv2.imwrite(str(tmp_path / "frames" / "001.png"), np.zeros((10, 20, 3), np.uint8))
    camera = FilesCamera(tmp_path / "frames", calib)
    camera.frame()
    with pytest.raises(CameraError, match="calibration is for"):
        camera.frame()
