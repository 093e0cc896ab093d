"""What perception concluded, drawn on the image it looked at: boxes, axes, names and predicates.

Works from any plugin's world-frame detections and the camera's calibration, so the oracle's truth
and posenet's estimates are drawn the same way, and a person can see at a glance where a pose or a
slot assignment went wrong.
"""

from __future__ import annotations

import cv2
import numpy as np

from perception import bop, lens
from perception.camera import Intrinsics

PANEL_WIDTH = 360
UNKNOWN_COLOUR = (255, 180, 0)
KNOWN_COLOUR = (60, 220, 60)


def box_corners(lo, hi) -> np.ndarray:
    """The eight corners of an axis-aligned box, corner i taking hi on axis k where bit k of i is set
    (x the highest bit), so two corners share an edge exactly when their indices differ in one bit."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def draw_box(img: np.ndarray, uv: np.ndarray, colour, thickness: int = 1) -> None:
    """The twelve edges of a box whose eight corners (ordered as `box_corners`) project to `uv`."""
    for a in range(8):
        for b in range(a + 1, 8):
            if bin(a ^ b).count("1") == 1:
                cv2.line(img, tuple(uv[a]), tuple(uv[b]), colour, thickness, cv2.LINE_AA)


def _box_corners(label: str) -> np.ndarray:
    return box_corners(*bop.model_mesh(label if label in bop.OBJ_IDS else "red_button").bounds)


def draw_perception(
    image_rgb: np.ndarray,
    intrinsics: Intrinsics,
    camera_pose: np.ndarray,
    detections,
    predicates: list[str],
    title: str = "",
) -> np.ndarray:
    """The image with every detection's 3D box, axes (x red, y green, z blue, 3 cm) and name, and a
    panel on the right listing the predicates perceived from them. Drawn through the lens of
    `intrinsics`, so a distorted frame gets boxes where its pixels are."""
    img = image_rgb.copy()
    K = intrinsics.K
    world_to_camera = np.linalg.inv(camera_pose)
    for d in detections:
        T = world_to_camera @ d.pose
        if T[2, 3] <= 0.02:
            continue
        colour = UNKNOWN_COLOUR if d.label == bop.UNKNOWN else KNOWN_COLOUR
        pts = _box_corners(d.label) @ T[:3, :3].T + T[:3, 3]
        uv = lens.project(intrinsics, pts).round().astype(int)
        draw_box(img, uv, colour)
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        cv2.drawFrameAxes(img, K, np.asarray(intrinsics.distortion, float), rvec, T[:3, 3], 0.03, 2)
        text = d.name or d.label
        if d.score < 1.0:
            text += f" {d.score:.2f}"
        cv2.putText(img, text, tuple(uv.min(0) - [0, 4]), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    panel = np.full((img.shape[0], PANEL_WIDTH, 3), 250, np.uint8)
    y = 24
    for line in ([title] if title else []) + sorted(predicates):
        cv2.putText(panel, line[:48], (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
        y += 20
    return np.hstack([img, panel])
