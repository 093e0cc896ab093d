"""A distorting lens in the cell: the frame bends as the lens model says, undistorting it gives back the
pinhole render, and posenet, which sees only the frame and its calibration, finds the same table and
parts through the lens as without it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.cell import Cell
from app.executor import observe
from app.scene import random_scene, with_sensor
from perception import lens
from perception.camera import AZURE_LIKE_DISTORTION

SEED = 5003


def _marker_corners(rgb: np.ndarray, marker_id: int = 0) -> np.ndarray:
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    assert ids is not None and marker_id in ids.ravel(), "marker not found"
    return corners[list(ids.ravel()).index(marker_id)].reshape(4, 2)


def _true_corners(cell: Cell, marker_id: int = 0) -> np.ndarray:
    """The marker's black-square corners in the camera frame, in ArUco's order."""
    m = next(m for m in (cell.scene.marker, *cell.scene.extra_markers) if m.id == marker_id)
    h = m.size / 2
    local = np.array([[-h, h, 0, 1], [h, h, 0, 1], [h, -h, 0, 1], [-h, -h, 0, 1]])
    return (np.linalg.inv(cell.camera_pose) @ m.pose() @ local.T).T[:, :3]


def test_the_frame_bends_as_the_lens_model_says():
    spec = with_sensor(random_scene(SEED), noise_sigma=0.0, blur_sigma=0.0)
    k = spec.camera.intrinsics
    assert lens.distorts(k) and k.distortion == AZURE_LIKE_DISTORTION
    with Cell(spec) as cell:
        frame = cell.render()
        assert frame.rgb.shape == (k.height, k.width, 3)
        for marker_id in (0, 2, 3):  # the table's marker and two far off the optical axis
            seen = _marker_corners(frame.rgb, marker_id)
            pts = _true_corners(cell, marker_id)
            # ArUco's corners on an ideal pinhole render of this cell are within about 1 px (mean 0.6)
            through_lens = np.linalg.norm(seen - lens.project(k, pts), axis=1).mean()
            pinhole = np.linalg.norm(seen - lens.pinhole(k).project(pts), axis=1).mean()
            assert through_lens < 1.2, (marker_id, through_lens)
            if marker_id != 0:
                assert pinhole > 3.0, (marker_id, pinhole)  # the lens is not a rounding error


def test_undistorting_the_frame_gives_back_the_pinhole_render():
    bent = with_sensor(random_scene(SEED), noise_sigma=0.0, blur_sigma=0.0)
    with Cell(bent) as cell:
        distorted = cell.render().rgb
        straight = cell.render(intrinsics=lens.pinhole(bent.camera.intrinsics)).rgb
    back = lens.undistort(distorted, bent.camera.intrinsics)
    inner = (slice(40, -40), slice(60, -60))  # the undistorted frame's rim has no source pixels
    err = np.abs(back[inner].astype(int) - straight[inner].astype(int))
    raw = np.abs(distorted[inner].astype(int) - straight[inner].astype(int))
    assert err.mean() < 2.5 and raw.mean() > 2 * err.mean(), (err.mean(), raw.mean())


def test_posenet_sees_through_the_lens():
    pytest.importorskip("torch")
    from perception.posenet.plugin import PosenetPerception, default_checkpoint

    plugin = PosenetPerception(default_checkpoint())
    found = {}
    for name, spec in (("pinhole", random_scene(SEED)), ("lens", with_sensor(random_scene(SEED)))):
        with Cell(spec) as cell:
            obs = observe(cell)
            dets = plugin.perceive(obs)
            truth = np.linalg.inv(cell.camera_pose) @ cell.marker_pose()
            table_mm = np.linalg.norm(plugin.last["marker_camera"][:3, 3] - truth[:3, 3]) * 1000
            assert table_mm < 1.5, (name, table_mm)
            found[name] = {d.name: d.pose for d in dets if d.name}
            errors = [np.linalg.norm(found[name][n][:3, 3] - cell.pose(n)[:3, 3]) * 1000 for n in found[name]]
            assert len(found[name]) >= 4 and np.median(errors) < 6.0, (name, errors)
    both = set(found["pinhole"]) & set(found["lens"])
    assert len(both) >= 4
