"""Whether a look-alike button's face can be seen: the thesis's face-visibility test.

With the camera centre C at the origin of the camera frame, the button's centre O = t and its face
centre F = t + R b, the angle alpha at F between F->C and F->O follows from the law of cosines. Seen
face-on alpha is 180 degrees, edge-on 90; the face counts as hidden when alpha < 90 deg + beta.
"""

from __future__ import annotations

import numpy as np

BETA = np.radians(5.0)


def face_angle(camera_to_object: np.ndarray, face_centre: np.ndarray) -> float:
    """alpha (radians) for a button at `camera_to_object` with face centre `face_centre` (object frame)."""
    t = camera_to_object[:3, 3]
    f = t + camera_to_object[:3, :3] @ face_centre
    a = np.linalg.norm(f)  # |FC|
    b = np.linalg.norm(f - t)  # |FO|
    c = np.linalg.norm(t)  # |CO|
    return float(np.arccos(np.clip((a * a + b * b - c * c) / (2 * a * b), -1.0, 1.0)))


def face_visible(camera_to_object: np.ndarray, face_centre: np.ndarray, beta: float = BETA) -> bool:
    return face_angle(camera_to_object, face_centre) >= np.pi / 2 + beta


MIN_FACE_FRACTION = 0.5  # less of the face than this in view: the design cannot be read
MIN_FACE_PX = 40  # a face smaller than this many pixels shows no design a network could read


def face_mask(camera_to_object: np.ndarray, face_centre: np.ndarray, radius: float, k) -> np.ndarray:
    """Pixels the face disc covers if nothing is in front of it (boolean image)."""
    import cv2

    t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    disc = np.column_stack([radius * np.cos(t), radius * np.sin(t), np.zeros_like(t)]) + face_centre
    cam = disc @ camera_to_object[:3, :3].T + camera_to_object[:3, 3]
    mask = np.zeros((k.height, k.width), np.uint8)
    if np.any(cam[:, 2] <= 1e-3):
        return mask.astype(bool)
    cv2.fillConvexPoly(mask, np.round(k.project(cam) * 4).astype(np.int32), 1, cv2.LINE_8, shift=2)
    return mask.astype(bool)


def face_readable(
    camera_to_object: np.ndarray, face_centre: np.ndarray, radius: float, k, visible: np.ndarray
) -> tuple[bool, str]:
    """Whether a look-alike's design can be read in this image, and if not why: the face turned away
    (the angle rule), fewer than MIN_FACE_PX pixels of it inside the image (far away, or beyond the
    image's edge: the mask holds only the pixels in the image), or less than MIN_FACE_FRACTION of those
    unhidden by another part."""
    if not face_visible(camera_to_object, face_centre):
        return False, "angle"
    face = face_mask(camera_to_object, face_centre, radius, k)
    total = int(np.count_nonzero(face))
    if total < MIN_FACE_PX:
        return False, "small"
    if np.count_nonzero(face & visible) < MIN_FACE_FRACTION * total:
        return False, "occluded"
    return True, ""


def _disc_samples(n: int = 256) -> np.ndarray:
    """n points spread evenly over the unit disc (a sunflower spiral): equal area each, so the share
    of them in the image is the share of the face's area there."""
    k = np.arange(n) + 0.5
    r, theta = np.sqrt(k / n), k * np.pi * (3.0 - np.sqrt(5.0))
    return np.column_stack([r * np.cos(theta), r * np.sin(theta)])


DISC = _disc_samples()


def face_px_in_frame(
    camera_to_object: np.ndarray, face_centre: np.ndarray, radius: float, K: np.ndarray, hw: tuple[int, int]
) -> float:
    """The face's area inside an image of size `hw` (height, width), in pixels, as `face_mask` counts
    it: a face mostly beyond the image's edge is what `face_readable` calls "small", and a robot can
    apply that to a pose it believes (a part in front of the face it cannot tell from the pose alone)."""
    disc = np.column_stack([radius * DISC, np.zeros(len(DISC))]) + face_centre
    cam = disc @ camera_to_object[:3, :3].T + camera_to_object[:3, 3]
    if np.any(cam[:, 2] <= 1e-3):
        return 0.0
    px = cam[:, :2] / cam[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    h, w = hw
    inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    rim = np.column_stack([radius * np.cos(t), radius * np.sin(t), np.zeros_like(t)]) + face_centre
    rim_cam = rim @ camera_to_object[:3, :3].T + camera_to_object[:3, 3]
    uv = rim_cam[:, :2] / rim_cam[:, 2:] * [K[0, 0], K[1, 1]]
    area = 0.5 * abs(float(np.dot(uv[:, 0], np.roll(uv[:, 1], 1)) - np.dot(uv[:, 1], np.roll(uv[:, 0], 1))))
    return area * float(np.mean(inside))
