"""Background photos of the empty table for augmented-reality data, each with its camera and table pose.

Two sources: a folder of a user's real photos with their calibration (OpenCV YAML or JSON: K and
distortion), or photos taken in the simulated cell by a camera moved around the marker like the
thesis's hand-held video (`capture`). Either way the table pose comes from the marker in the photo,
never from the simulator; photos that cannot be used are listed with the reason and skipped.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from domains import pose as P
from perception.aruco import MarkerNotFoundError, check_photo
from perception.camera import Intrinsics, look_at

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
DISTANCES = {"near": (0.22, 0.34), "far": (0.42, 0.56), "mixed": (0.22, 0.56)}  # m, camera to marker
# "cell": the cell's own fixed camera, its eye and aim jittered (m), as a person would photograph the table
# from about where the camera is mounted; the data a net for this cell should be trained on
CELL_JITTER = (0.04, 0.03)
CAPTURE_MODES = (*DISTANCES, "cell")


class CalibrationError(ValueError):
    """A calibration file that is missing or unreadable; one line naming the file and what it needs."""


@dataclass(frozen=True)
class Background:
    image: np.ndarray  # (H, W, 3) uint8 RGB, undistorted
    intrinsics: Intrinsics  # of the undistorted image (no distortion left)
    table: np.ndarray  # camera-to-table (marker) transform, 4x4
    source: str
    marker_error_px: float
    table_truth: np.ndarray | None = None  # captured in the simulator only: for reporting the marker's error


def load_calibration(path: str | Path) -> Intrinsics:
    """K and distortion from an OpenCV FileStorage YAML/XML (`camera_matrix` or `K`, and
    `distortion_coefficients` or `D`) or a JSON with the same keys, plus the image size."""
    path = Path(path)
    if not path.exists():
        raise CalibrationError(f"{path}: no such calibration file; give --calibration with K and distortion")
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(path.read_text())
            K = np.asarray(data.get("K", data.get("camera_matrix")), float).reshape(3, 3)
            dist = np.asarray(data.get("D", data.get("distortion_coefficients", [0] * 5)), float).ravel()
            width, height = int(data["width"]), int(data["height"])
        else:
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
            node = fs.getNode("camera_matrix") if not fs.getNode("camera_matrix").empty() else fs.getNode("K")
            K = node.mat()
            dnode = fs.getNode("distortion_coefficients")
            dnode = dnode if not dnode.empty() else fs.getNode("D")
            dist = dnode.mat().ravel() if not dnode.empty() else np.zeros(5)
            width = int(fs.getNode("image_width").real())
            height = int(fs.getNode("image_height").real())
            fs.release()
            if K is None or width <= 0 or height <= 0:
                raise KeyError("camera_matrix/K, image_width, image_height")
    except (KeyError, ValueError, TypeError, cv2.error, json.JSONDecodeError) as exc:
        raise CalibrationError(
            f"{path}: unreadable calibration ({exc}); needs K (3x3), distortion, width and height"
        ) from None
    return Intrinsics(
        width, height, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), tuple(float(d) for d in dist)
    )


def _usable(image: np.ndarray, k: Intrinsics, marker_id: int, marker_size: float, source: str) -> Background:
    K = k.K
    dist = np.asarray(k.distortion, float)
    if np.any(dist):
        image = cv2.undistort(image, K, dist)
    pose = check_photo(image, K, np.zeros(5), marker_id, marker_size)
    clean = Intrinsics(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
    return Background(image, clean, pose.camera_to_marker, source, pose.reprojection_px)


def load_backgrounds(
    folder: str | Path, calibration: Intrinsics, marker_id: int, marker_size: float
) -> tuple[list[Background], list[tuple[str, str]]]:
    """Every usable photo in `folder`, and (file, reason) for every one skipped."""
    folder = Path(folder)
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise CalibrationError(f"{folder}: no photos ({', '.join(IMAGE_SUFFIXES)})")
    usable, skipped = [], []
    for f in files:
        bgr = cv2.imread(str(f))
        if bgr is None:
            skipped.append((str(f), "not a readable image"))
            continue
        if (bgr.shape[1], bgr.shape[0]) != (calibration.width, calibration.height):
            skipped.append(
                (
                    str(f),
                    f"size {bgr.shape[1]}x{bgr.shape[0]} differs from the calibration's "
                    f"{calibration.width}x{calibration.height}",
                )
            )
            continue
        try:
            usable.append(_usable(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), calibration, marker_id, marker_size, str(f)))
        except MarkerNotFoundError as exc:
            skipped.append((str(f), str(exc)))
    return usable, skipped


def jittered_cell_pose(camera, rng: np.random.Generator) -> np.ndarray:
    """A camera pose about where the cell camera (`camera`: its eye and target) is mounted, eye and aim
    jittered by CELL_JITTER, as a person photographing the table from there would hold it."""
    eye = np.asarray(camera.eye) + rng.uniform(-CELL_JITTER[0], CELL_JITTER[0], 3)
    aim = np.asarray(camera.target) + np.r_[rng.uniform(-CELL_JITTER[1], CELL_JITTER[1], 2), 0.0]
    return look_at(eye, aim)


def capture(cell, n: int, distance: str = "near", seed: int = 0) -> tuple[list[Background], list[tuple[str, str]]]:
    """Photos of the cell's table from `n` camera poses around its marker (the hand-held video).

    The cell should hold no objects; its own camera intrinsics are used. Poses: distance from the
    marker drawn from `DISTANCES[distance]`, elevation 35-75 degrees, any azimuth, aim jittered by a
    few centimetres so the marker is not always at the centre.
    """
    if distance not in CAPTURE_MODES:
        raise ValueError(f"unknown capture distance {distance!r}; valid: {', '.join(CAPTURE_MODES)}")
    rng = np.random.default_rng(seed)
    marker = cell.marker_pose()[:3, 3]
    m = cell.scene.marker
    usable, skipped = [], []
    for i in range(n):
        if distance == "cell":
            usable_or_skip(cell, jittered_cell_pose(cell.scene.camera, rng), m, i, usable, skipped)
            continue
        r = rng.uniform(*DISTANCES[distance])
        elevation = np.radians(rng.uniform(35, 75))
        azimuth = rng.uniform(-np.pi, np.pi)
        aim = marker + np.r_[rng.uniform(-0.06, 0.06, 2), 0.0]
        eye = aim + r * np.array(
            [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)]
        )
        usable_or_skip(cell, look_at(eye, aim), m, i, usable, skipped)
    return usable, skipped


def usable_or_skip(cell, camera: np.ndarray, marker, i: int, usable: list, skipped: list) -> None:
    """Photograph the table from `camera`; keep the photo with its marker pose, or list why not."""
    frame = cell.render(camera_pose=camera)
    try:
        bg = _usable(frame.rgb, frame.intrinsics, marker.id, marker.size, f"capture {i}")
        usable.append(
            Background(
                bg.image, bg.intrinsics, bg.table, bg.source, bg.marker_error_px, P.inverse(camera) @ cell.marker_pose()
            )
        )
    except MarkerNotFoundError as exc:
        skipped.append((f"capture {i}", str(exc)))
