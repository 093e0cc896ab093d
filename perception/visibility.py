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
