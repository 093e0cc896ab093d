"""Whether a look-alike button's face can be seen: the thesis's face-visibility test.

With the camera centre C at the origin of the camera frame, the button's centre O = t and its face
centre F = t + R b, the angle alpha at F between F->C and F->O follows from the law of cosines. Seen
face-on alpha is 180 degrees, edge-on 90; the face counts as hidden when alpha < 90 deg + beta.
"""

from __future__ import annotations

import numpy as np

from perception.camera import Intrinsics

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


def face_px_in_frame(
    camera_to_object: np.ndarray, face_centre: np.ndarray, radius: float, K: np.ndarray, hw: tuple[int, int]
) -> int:
    """The face's pixels inside an image of size `hw` (height, width), counted by `face_mask` as the
    dataset's truth counts them: a face mostly beyond the image's edge is what `face_readable` calls
    "small", and a robot can apply that to a pose it believes (a part in front of the face it cannot
    tell from the pose alone)."""
    k = Intrinsics(hw[1], hw[0], float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    return int(np.count_nonzero(face_mask(camera_to_object, face_centre, radius, k)))
