"""The camera as perception sees it: a `CameraBackend` gives frames with their calibration and time.

Perception never asks a camera for more than a real one gives: the image, the intrinsics, the lens
distortion, and when the frame was taken. The cell's simulated camera implements it (in app/cell.py,
beside the simulator), and `FilesCamera` serves a folder of photos with a calibration file, so a
recorded session or a real camera's snapshots run through the same perception code.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from perception.camera import Intrinsics

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class CameraError(ValueError):
    pass


@dataclass(frozen=True)
class CameraFrame:
    rgb: np.ndarray  # (H, W, 3) uint8, as the sensor gave it (distorted, if the lens distorts)
    intrinsics: Intrinsics
    distortion: np.ndarray  # OpenCV coefficients (k1, k2, p1, p2, k3, ...)
    timestamp: float  # s


class CameraBackend(Protocol):
    name: str
    intrinsics: Intrinsics
    distortion: np.ndarray

    def frame(self) -> CameraFrame: ...


class FilesCamera:
    """Photos from a folder, in name order, one per `frame()`, with the calibration from a file
    (OpenCV YAML/XML or JSON, as `perception.backgrounds.load_calibration` reads). The time stamp is
    the file's modification time, which a camera's own writer sets when it saves the shot."""

    name = "files"

    def __init__(self, folder: str | Path, calibration: str | Path):
        from perception.backgrounds import load_calibration

        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise CameraError(f"{self.folder}: no such folder of images")
        self.files = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise CameraError(f"{self.folder}: no images ({', '.join(IMAGE_SUFFIXES)})")
        self.intrinsics = load_calibration(calibration)
        self.distortion = np.asarray(self.intrinsics.distortion or (0.0,) * 5, float)
        self.served = 0

    def __len__(self) -> int:
        return len(self.files)

    def frame(self) -> CameraFrame:
        if self.served >= len(self.files):
            raise CameraError(f"{self.folder}: no more frames (all {len(self.files)} served)")
        path = self.files[self.served]
        self.served += 1
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise CameraError(f"{path}: not a readable image")
        k = self.intrinsics
        if bgr.shape[:2] != (k.height, k.width):
            raise CameraError(
                f"{path}: image is {bgr.shape[1]}x{bgr.shape[0]} but the calibration is for {k.width}x{k.height}"
            )
        return CameraFrame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), k, self.distortion, path.stat().st_mtime)
