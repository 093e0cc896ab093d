"""The pinhole camera: intrinsics, projection, and the OpenGL matrices that make a render match it.

Everything here uses the OpenCV camera frame (x right, y down, z forward) and OpenCV's pixel
convention (integer coordinates at pixel centres), so a point projected here lands on the pixel where
the renderer draws it and where `cv2.projectPoints` puts it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from domains import pose as P


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics plus optional OpenCV distortion (k1, k2, p1, p2, k3)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, factor: float) -> Intrinsics:
        """Intrinsics of the same camera with the image resized by `factor` (pixel centres kept)."""
        return Intrinsics(
            round(self.width * factor),
            round(self.height * factor),
            self.fx * factor,
            self.fy * factor,
            (self.cx + 0.5) * factor - 0.5,
            (self.cy + 0.5) * factor - 0.5,
            self.distortion,
        )

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(N, 3) points in the camera frame -> (N, 2) pixels; no distortion (renders have none)."""
        pts = np.atleast_2d(points_cam)
        return np.column_stack([self.fx * pts[:, 0] / pts[:, 2] + self.cx, self.fy * pts[:, 1] / pts[:, 2] + self.cy])

    def gl_projection(self, near: float = 0.01, far: float = 5.0) -> list[float]:
        """Column-major OpenGL projection whose pixels coincide with this pinhole model.

        Offsets measured against pybullet's TinyRenderer (tests/test_camera.py): its columns already sit
        on OpenCV's pixel centres, its rows are counted from the bottom, which moves them by one pixel.
        """
        w, h = self.width, self.height
        m = np.zeros((4, 4))
        m[0, 0] = 2 * self.fx / w
        m[0, 2] = 1 - 2 * self.cx / w
        m[1, 1] = 2 * self.fy / h
        m[1, 2] = 2 * (self.cy + 1.0) / h - 1
        m[2, 2] = -(far + near) / (far - near)
        m[2, 3] = -2 * far * near / (far - near)
        m[3, 2] = -1.0
        return m.T.flatten().tolist()


AZURE_KINECT_1280x720 = Intrinsics(1280, 720, 612.95, 612.92, 635.21, 367.68)
# A mild Brown-Conrady lens (k1, k2, p1, p2, k3) for the held-out cell renders: chosen, not measured (the
# reference gives no coefficients); it moves a point at 0.8 of the half-diagonal by about 13 px, the
# order of a wide colour camera's residual distortion.
AZURE_LIKE_DISTORTION = (0.09, -0.07, 0.0006, -0.0002, 0.0)

_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World pose of an OpenCV camera at `eye` looking at `target`, image up as close to `up` as allowed."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("camera view direction is parallel to its up vector; pick another up")
    x /= np.linalg.norm(x)
    return P.make(eye, np.column_stack([x, np.cross(z, x), z]))


def gl_view(camera_pose: np.ndarray) -> list[float]:
    """Column-major OpenGL view matrix for an OpenCV camera at `camera_pose` in the world."""
    return P.inverse(camera_pose @ _CV_TO_GL).T.flatten().tolist()
