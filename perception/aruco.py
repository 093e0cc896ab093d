"""The table's pose from the printed ArUco marker: what makes a photo usable for AR data and the cell
camera calibratable.

The marker frame is the table-surface frame: origin at the marker's centre, x along its top edge to
the right as printed, y toward its top, z out of the table. Photos are checked before use: no marker,
a marker too near the border (its corners are where lens distortion and cropping bite) and a blurred
photo (variance of the Laplacian) are rejected with the reason.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import cv2
import numpy as np

from domains import pose as P
from domains.meshes import MARKER_DICT

BORDER_PX = 20  # a marker corner closer than this to the image edge is rejected
MIN_SHARPNESS = 15.0  # variance of the Laplacian below this: too blurred


@dataclass(frozen=True)
class MarkerPose:
    camera_to_marker: np.ndarray  # marker (table) frame in the camera frame, 4x4
    corners: np.ndarray  # (4, 2) pixels: top-left, top-right, bottom-right, bottom-left
    reprojection_px: float
    ids: tuple[int, ...] = ()  # the markers seen whole in the image and used in the solve


class MarkerNotFoundError(ValueError):
    """No usable marker in a photo; the message says why (one line)."""


def sharpness(image: np.ndarray) -> float:
    return float(cv2.Laplacian(_grey(image), cv2.CV_64F).var())


SEARCH_MARGIN_PX = 60  # around last frame's corners: wider than any adaptive-threshold window


_LOCAL = threading.local()


def _detector() -> cv2.aruco.ArucoDetector:
    """One detector a thread (dataset workers detect side by side), built once: not once a frame."""
    if getattr(_LOCAL, "detector", None) is None:
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX  # sub-pixel corners: depth hangs on them
        _LOCAL.detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(MARKER_DICT), params)
    return _LOCAL.detector


def _markers_in(grey: np.ndarray, origin=(0, 0)) -> dict[int, np.ndarray]:
    corners, ids, _ = _detector().detectMarkers(grey)
    if ids is None:
        return {}
    shift = np.asarray(origin, np.float64)
    return {int(i): c.reshape(4, 2).astype(np.float64) + shift for i, c in zip(ids.ravel(), corners, strict=True)}


def find_markers(image: np.ndarray, near: dict[int, np.ndarray] | None = None) -> dict[int, np.ndarray]:
    """Every marker of the dictionary in the image: id -> (4, 2) sub-pixel corners. One detector pass
    serves all the table's markers (each pass is a few milliseconds of a frame).

    `near`: the markers a fixed camera saw last frame. The pass then covers only each one's box and a
    margin (the cell's four markers: a tenth of the image's pixels), and the whole image only when
    one of them is not found in its box: a part or the arm over a marker costs the full pass, nothing
    else does. The margin is wider than the detector's thresholding windows, so the corners are those
    the whole-image pass finds."""
    if near:
        h, w = image.shape[:2]
        found: dict[int, np.ndarray] = {}
        for marker_id, corners in near.items():
            x0, y0 = (max(0, int(v) - SEARCH_MARGIN_PX) for v in corners.min(axis=0))
            x1, y1 = (int(v) + SEARCH_MARGIN_PX + 1 for v in corners.max(axis=0))
            box = _markers_in(_grey(image[y0 : min(h, y1), x0 : min(w, x1)]), (x0, y0))
            if marker_id not in box:
                break
            found.update(box)
        else:
            return found
    return _markers_in(_grey(image))


def _grey(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image


def detect(image: np.ndarray, K: np.ndarray, distortion, marker_id: int, size: float, found=None) -> MarkerPose:
    """Find marker `marker_id` (black side `size` m) and solve its pose; raises MarkerNotFoundError.
    `found`: the image's `find_markers`, where the caller has it already."""
    found = find_markers(image) if found is None else found
    if marker_id not in found:
        seen = sorted(found)
        raise MarkerNotFoundError(f"no marker {marker_id} found" + (f" (saw ids {seen})" if seen else ""))
    c = found[marker_id]
    h, w = image.shape[:2]
    if (
        c[:, 0].min() < BORDER_PX
        or c[:, 1].min() < BORDER_PX
        or c[:, 0].max() > w - BORDER_PX
        or c[:, 1].max() > h - BORDER_PX
    ):
        raise MarkerNotFoundError(f"marker {marker_id} is within {BORDER_PX} px of the image border")
    s = size / 2
    obj = np.array([[-s, s, 0], [s, s, 0], [s, -s, 0], [-s, -s, 0]], np.float64)
    dist = np.asarray(distortion, np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, c, K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        raise MarkerNotFoundError(f"marker {marker_id} pose could not be solved")
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    err = float(np.linalg.norm(proj.reshape(4, 2) - c, axis=1).mean())
    return MarkerPose(P.make(tvec.ravel(), cv2.Rodrigues(rvec)[0]), c, err, (marker_id,))


def check_photo(image: np.ndarray, K: np.ndarray, distortion, marker_id: int, size: float) -> MarkerPose:
    """`detect` plus the sharpness check; raises MarkerNotFoundError with the reason."""
    found = detect(image, K, distortion, marker_id, size)
    sharp = sharpness(image)
    if sharp < MIN_SHARPNESS:
        raise MarkerNotFoundError(f"too blurred (variance of the Laplacian {sharp:.1f} < {MIN_SHARPNESS})")
    return found


def detect_table(image: np.ndarray, K: np.ndarray, distortion, layout, found=None) -> MarkerPose:
    """The table pose from every declared marker in view, solved together.

    `layout` is [(id, black side, pose in the table frame)], the table's own marker first (identity).
    The corners of all markers found go into one PnP, started from the best single-marker pose, so the
    tilt is pinned by points spread across the table rather than by one marker's four corners. With a
    single marker in view this is `detect` on it; none in view raises MarkerNotFoundError. `found`:
    the image's `find_markers`, where the caller has it already."""
    markers = find_markers(image) if found is None else found
    solved, ids = [], []
    for marker_id, size, T_table_marker in layout:
        try:
            pose = detect(image, K, distortion, marker_id, size, markers)
        except MarkerNotFoundError:
            continue
        ids.append(marker_id)
        s = size / 2
        local = np.array([[-s, s, 0, 1], [s, s, 0, 1], [s, -s, 0, 1], [-s, -s, 0, 1]], np.float64)
        solved.append((pose, (local @ np.asarray(T_table_marker).T)[:, :3], T_table_marker))
    if not solved:
        ids = ", ".join(str(m[0]) for m in layout)
        raise MarkerNotFoundError(f"none of the table's markers ({ids}) found")
    first, _, T_first = solved[0]
    start = first.camera_to_marker @ np.linalg.inv(T_first)
    if len(solved) == 1:
        return MarkerPose(start, first.corners, first.reprojection_px, tuple(ids))
    points = np.vstack([pts for _, pts, _ in solved])
    pixels = np.vstack([p.corners for p, _, _ in solved])
    rvec, _ = cv2.Rodrigues(start[:3, :3])
    dist = np.asarray(distortion, np.float64)
    ok, rvec, tvec = cv2.solvePnP(points, pixels, K, dist, rvec, start[:3, 3].copy(), True, cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return MarkerPose(start, first.corners, first.reprojection_px, tuple(ids))
    proj, _ = cv2.projectPoints(points, rvec, tvec, K, dist)
    err = float(np.linalg.norm(proj.reshape(-1, 2) - pixels, axis=1).mean())
    return MarkerPose(P.make(tvec.ravel(), cv2.Rodrigues(rvec)[0]), pixels, err, tuple(ids))
