"""A real lens: distorting a pinhole render as a camera would, undistorting a frame for the network,
and projecting points through the lens.

The renderer only draws pinhole images, so a distorted frame is made by rendering a pinhole canvas with
the same focal lengths and room around it, then sampling, for every pixel of the distorted frame, the
point of the canvas its ray goes through (`cv2.undistortPoints`, iterated to a hundredth of a pixel).
Going the other way (`undistort`) is the same remap OpenCV's rectification builds. Both maps depend
only on the intrinsics, so they are built once per camera and kept.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import cv2
import numpy as np

from perception.camera import Intrinsics

# undistortPoints stops when a step moves less than this (normalised units, about 1e-4 px) or after 50
_ITERATE = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-7)


def distorts(k: Intrinsics) -> bool:
    return bool(k.distortion) and any(abs(float(c)) > 0 for c in k.distortion)


def pinhole(k: Intrinsics) -> Intrinsics:
    """The same camera without its lens distortion: the frame `undistort` gives is taken with it."""
    return replace(k, distortion=(0.0,) * 5)


@lru_cache(maxsize=8)
def distort_maps(k: Intrinsics) -> tuple[Intrinsics, np.ndarray, np.ndarray]:
    """The pinhole canvas to render, and for each pixel of the distorted frame its canvas coordinates
    (float32 maps for cv2.remap). The canvas keeps fx, fy and grows by whole pixels on each side until
    every ray of the frame lands inside it."""
    u, v = np.meshgrid(np.arange(k.width, dtype=np.float64), np.arange(k.height, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], -1).reshape(-1, 1, 2)
    xy = cv2.undistortPoints(pts, k.K, np.asarray(k.distortion, float), criteria=_ITERATE).reshape(-1, 2)
    up, vp = k.fx * xy[:, 0] + k.cx, k.fy * xy[:, 1] + k.cy
    left, top = max(0, int(np.ceil(-up.min())) + 1), max(0, int(np.ceil(-vp.min())) + 1)
    right = max(0, int(np.ceil(up.max() - (k.width - 1))) + 1)
    bottom = max(0, int(np.ceil(vp.max() - (k.height - 1))) + 1)
    canvas = Intrinsics(k.width + left + right, k.height + top + bottom, k.fx, k.fy, k.cx + left, k.cy + top)
    map_x = (up + left).reshape(k.height, k.width).astype(np.float32)
    map_y = (vp + top).reshape(k.height, k.width).astype(np.float32)
    return canvas, map_x, map_y


def distort(canvas_image: np.ndarray, k: Intrinsics, nearest: bool = False) -> np.ndarray:
    """The frame the lens of `k` gives from a pinhole render of `distort_maps(k)`'s canvas. `nearest`
    for label images (segmentation), which must not be blended."""
    _, map_x, map_y = distort_maps(k)
    if nearest:
        rows = np.clip(np.rint(map_y).astype(int), 0, canvas_image.shape[0] - 1)
        cols = np.clip(np.rint(map_x).astype(int), 0, canvas_image.shape[1] - 1)
        return canvas_image[rows, cols]
    return cv2.remap(canvas_image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


@lru_cache(maxsize=8)
def _undistort_maps(k: Intrinsics, target: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-point maps (1/32 px): remap reads them in 60 % of the time of float maps, a frame's pixels
    moving by under 0.04 grey levels on average."""
    return cv2.initUndistortRectifyMap(
        k.K, np.asarray(k.distortion, float), None, target.K, (target.width, target.height), cv2.CV_16SC2
    )


def undistort(image: np.ndarray, k: Intrinsics, target: Intrinsics | None = None) -> np.ndarray:
    """`image`, taken through the lens of `k`, as the distortion-free `target` camera (default: `k`'s
    own pinhole) would have taken it."""
    target = target or pinhole(k)
    if image.shape[:2] != (k.height, k.width):
        raise ValueError(f"image is {image.shape[1]}x{image.shape[0]} but the calibration is for {k.width}x{k.height}")
    map_x, map_y = _undistort_maps(k, target)
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def project(k: Intrinsics, points_cam: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points -> (N, 2) pixels through the lens (pinhole when it does not distort)."""
    pts = np.atleast_2d(np.asarray(points_cam, float))
    if not distorts(k):
        return k.project(pts)
    uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k.K, np.asarray(k.distortion, float))
    return uv.reshape(-1, 2)
