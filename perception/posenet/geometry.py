"""What the network sees: one affine warp from the camera image to the network input.

The warp is the 6DoF augmentation (a rotation by theta about the principal point and a scale s,
EfficientPose's: R' = Rz R, t' = Rz t, then t'_z / s, exact for the rotation since it is the camera
turning about its optical axis) followed by the crop-and-resize to the input. The crop either frames
the table's region of interest (a box in the table frame, projected through the camera-to-table
transform the marker gives) or the whole frame, letterboxed. Because crop and resize are a scale and
a shift, the input's intrinsics are simply K' = A K, and the network is told K' with every image.
Pixel coordinates follow OpenCV: integers at pixel centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

ROI_MARGIN = 0.03  # fraction of the projected box added on each side
GREY = (124, 116, 104)  # ImageNet mean: padding reads as zero after normalisation


@dataclass(frozen=True)
class Warp:
    """The affine from camera pixels to input pixels, and what it does to intrinsics and poses."""

    A: np.ndarray  # 3x3: crop + resize (applied after the augmentation)
    rot: float = 0.0  # augmentation angle (rad), about the principal point
    scale: float = 1.0  # augmentation scale
    centre: tuple[float, float] = (0.0, 0.0)  # principal point the augmentation turns about

    @property
    def M_aug(self) -> np.ndarray:
        c, s = np.cos(self.rot) * self.scale, np.sin(self.rot) * self.scale
        cx, cy = self.centre
        return np.array([[c, s, (1 - c) * cx - s * cy], [-s, c, s * cx + (1 - c) * cy], [0.0, 0.0, 1.0]])

    @property
    def matrix(self) -> np.ndarray:
        return self.A @ self.M_aug

    def K(self, K: np.ndarray) -> np.ndarray:
        return self.A @ K

    def pose(self, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, s = np.cos(self.rot), np.sin(self.rot)
        Rz = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        t2 = Rz @ t
        t2[2] /= self.scale
        return Rz @ R, t2

    def unpose(self, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inverse of `pose`: from what the network saw back to the camera's frame."""
        c, s = np.cos(self.rot), np.sin(self.rot)
        Rz = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        t2 = np.array(t, float).copy()
        t2[2] *= self.scale
        return Rz.T @ R, Rz.T @ t2

    def image(self, image: np.ndarray, out_hw: tuple[int, int], nearest: bool = False) -> np.ndarray:
        flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        border = 0 if image.ndim == 2 else GREY
        return cv2.warpAffine(
            image,
            self.matrix[:2],
            (out_hw[1], out_hw[0]),
            flags=flags,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=border,
        )


def box_corners(box: tuple) -> np.ndarray:
    (x0, x1), (y0, y1), (z0, z1) = box
    return np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], float)


def project(K: np.ndarray, T_cam: np.ndarray, points: np.ndarray) -> np.ndarray:
    p = points @ T_cam[:3, :3].T + T_cam[:3, 3]
    z = np.clip(p[:, 2:3], 1e-4, None)
    return (p[:, :2] / z) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]


def rect_to_A(x0: float, y0: float, w: float, out_hw: tuple[int, int]) -> np.ndarray:
    """Scale + shift taking the rectangle at (x0, y0) of width w (aspect of the input) onto the input."""
    s = out_hw[1] / w
    return np.array([[s, 0.0, s * (0.5 - x0) - 0.5], [0.0, s, s * (0.5 - y0) - 0.5], [0.0, 0.0, 1.0]])


def fit_rect(pixels: np.ndarray, out_hw: tuple[int, int], margin: float = ROI_MARGIN) -> tuple[float, float, float]:
    """The smallest rectangle of the input's aspect around `pixels` (plus a margin): x0, y0, width."""
    lo, hi = pixels.min(0), pixels.max(0)
    size = (hi - lo) * (1 + 2 * margin)
    centre = (lo + hi) / 2
    aspect = out_hw[1] / out_hw[0]
    w = max(size[0], size[1] * aspect)
    h = w / aspect
    return centre[0] - w / 2, centre[1] - h / 2, w


def roi_warp(
    K: np.ndarray,
    T_cam_table: np.ndarray,
    roi_box: tuple,
    out_hw: tuple[int, int],
    rot: float = 0.0,
    scale: float = 1.0,
    jitter: np.ndarray | None = None,
    image_hw: tuple[int, int] | None = None,
) -> Warp:
    """Frame the table's region of interest, after the given augmentation. `jitter` (3,) moves the
    rectangle by fractions of its width (x, y) and grows it (log scale), for training.

    Given the `image_hw`, the region is framed only as far as it lies inside the image: a camera close
    to the table and looking along it projects the region's near corners far beyond the image's edge
    (on one near background 22,000 px below a 720 px image), and framing all of it shrank the parts
    in the input to a few pixels, where the network found nothing."""
    aug = Warp(np.eye(3), rot, scale, (K[0, 2], K[1, 2]))
    px = project(K, T_cam_table, box_corners(roi_box))
    if image_hw is not None:
        h, w = image_hw
        (x0, y0), (x1, y1) = np.maximum(px.min(0), 0.0), np.minimum(px.max(0), [w - 1.0, h - 1.0])
        px = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]]) if x1 > x0 and y1 > y0 else px
    px = (np.c_[px, np.ones(len(px))] @ aug.M_aug.T)[:, :2]
    x0, y0, w = fit_rect(px, out_hw)
    if jitter is not None:
        aspect = out_hw[1] / out_hw[0]
        cx, cy = x0 + w / 2 + jitter[0] * w, y0 + w / aspect / 2 + jitter[1] * w / aspect
        w = w * float(np.exp(jitter[2]))
        x0, y0 = cx - w / 2, cy - w / aspect / 2
    return Warp(rect_to_A(x0, y0, w, out_hw), rot, scale, aug.centre)


def frame_warp(
    K: np.ndarray, image_hw: tuple[int, int], out_hw: tuple[int, int], rot: float = 0.0, scale: float = 1.0
) -> Warp:
    """The whole frame, letterboxed into the input."""
    h, w = image_hw
    aspect = out_hw[1] / out_hw[0]
    W = max(w, h * aspect)
    H = W / aspect
    return Warp(rect_to_A((w - W) / 2, (h - H) / 2, W, out_hw), rot, scale, (K[0, 2], K[1, 2]))


# -- colour augmentation (no geometry: poses stay true) ---------------------------------------------
def _brightness(img, m, rng):
    return img * (1 + rng.uniform(-1, 1) * 0.05 * m)


def _contrast(img, m, rng):
    mean = img.mean()
    return (img - mean) * (1 + rng.uniform(-1, 1) * 0.05 * m) + mean


def _saturation(img, m, rng):
    grey = img.mean(axis=2, keepdims=True)
    return (img - grey) * (1 + rng.uniform(-1, 1) * 0.06 * m) + grey


def _colour_cast(img, m, rng):
    return img * (1 + rng.uniform(-1, 1, 3) * 0.02 * m)


def _gamma(img, m, rng):
    return 255.0 * (np.clip(img, 0, 255) / 255.0) ** float(np.exp(rng.uniform(-1, 1) * 0.04 * m))


def _blur(img, m, rng):
    k = 1 + 2 * int(rng.integers(1, 1 + max(1, m // 5)))
    return cv2.GaussianBlur(img, (k, k), 0)


def _sharpen(img, m, rng):
    blur = cv2.GaussianBlur(img, (3, 3), 0)
    return img + (img - blur) * 0.1 * m


COLOUR_OPS = (_brightness, _contrast, _saturation, _colour_cast, _gamma, _blur, _sharpen)


def colour_augment(image: np.ndarray, rng: np.random.Generator, noise_sigma: float = 4.0) -> np.ndarray:
    """RandAugment-style: 1-3 photometric ops of magnitude 1-14, then Gaussian noise (uint8 in and out)."""
    img = image.astype(np.float32)
    for i in rng.choice(len(COLOUR_OPS), size=int(rng.integers(1, 4)), replace=False):
        img = COLOUR_OPS[i](img, int(rng.integers(1, 15)), rng)
    img = img + rng.normal(0.0, rng.uniform(0, noise_sigma), img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)
