"""Reading a look-alike's face: which design is printed on it, and which way it points.

The red and arrow buttons share one body; only the design on the face tells them apart, and the
arrow's design alone fixes its turn about its own axis (a body of revolution has none). Once a
button's pose is known to a millimetre (support prior, edge alignment), the face is a known ellipse in
the image: sampled on a polar grid there and compared with each catalogue design sampled on the same
grid at every turn, it gives the design and the turn. The comparison fits the observed samples as
a * design + b per candidate (one gain and offset for all channels: lighting scales and lifts a face,
it does not recolour it), so a uniform red face fits the red design and not the arrow's pattern, and
a black face with a white arrow fits the arrow's pattern at one turn only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import cv2
import numpy as np

from domains.buttons.catalogue import BUTTONS
from domains.meshes import TEXTURE_PX, button_texture

TURNS = 72  # samples around the face: 5 degrees apart, the turn's resolution
RADII = (0.2, 0.4, 0.6, 0.8)  # of the face's radius: inside the rim, which blends into the body
MIN_FACE_PX = 12.0  # a face narrower than this in the image shows no readable design
MIN_IN_FRAME = 0.5  # of the face's samples inside the image, or it is not read (the dataset's "hidden" share)
# a design explains at least this share more of a face's variation than a flat colour does, or nothing
# is printed where the face is taken to be (a lying button's stem end, a body seen from its side): on
# the validation split of data/cell4k every look-alike face in view read 1.4 or more, and every pose
# that put a face where the body or the stem end was read 1.09 or less
MIN_DESIGN_EVIDENCE = 1.2


@dataclass(frozen=True)
class FaceReading:
    design: str  # the catalogue look-alike whose design fits best
    turn: float  # radians about the button's own z: its pose turned by this shows the design aligned
    residuals: dict  # per look-alike, the RMS misfit of its best turn, in the image's 0-1 units
    contrast: float  # the second-best misfit over the best: 1 means the face says nothing
    evidence: float  # a flat colour's misfit over the best design's: 1 means no design is there at all

    def confident(self, ratio: float = 1.5) -> bool:
        return self.contrast >= ratio

    def shows_a_design(self) -> bool:
        return self.evidence >= MIN_DESIGN_EVIDENCE


def _grid(radius: float, z: float) -> np.ndarray:
    """Polar sample points on the face (button frame), (len(RADII), TURNS, 3)."""
    theta = np.arange(TURNS) * 2 * np.pi / TURNS
    r = np.asarray(RADII)[:, None] * radius
    return np.stack([r * np.cos(theta), r * np.sin(theta), np.full((len(RADII), TURNS), z)], axis=-1)


@cache
def design_samples(name: str) -> np.ndarray:
    """The design of look-alike `name` on the polar grid, RGB 0-1, (len(RADII), TURNS, 3): where the
    texture's UV mapping puts each grid point (`domains.meshes`: u, v = 0.5 + 0.5 x / r, 0.5 + 0.5 y / r
    on the face, v counted from the image's bottom row, as the renderer reads it)."""
    spec = BUTTONS[name]
    tex = cv2.cvtColor(button_texture(spec), cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0
    g = _grid(1.0, 0.0)
    shrink = 1 - 4 / TEXTURE_PX
    u = (0.5 + 0.5 * g[..., 0] * shrink) * TEXTURE_PX - 0.5
    v = (1.0 - (0.5 + 0.5 * g[..., 1] * shrink)) * TEXTURE_PX - 0.5
    out = cv2.remap(tex, u.astype(np.float32), v.astype(np.float32), cv2.INTER_LINEAR)
    out.setflags(write=False)
    return out


def face_samples(image_rgb: np.ndarray, K: np.ndarray, T_cam_obj: np.ndarray, name: str) -> np.ndarray | None:
    """The image on the face's polar grid (RGB 0-1, NaN where a grid point falls outside the image),
    or None when the face is too small in the image or less than MIN_IN_FRAME of it lies inside.
    A face the image's edge cuts is read from the part inside: taken as unreadable, the one hypothesis
    that put a look-alike's face where the image cuts it lost to any that put its face on the design
    seen elsewhere on the part (near AR test split: a red button standing at the image's edge laid
    down, a look-alike lying with its head beyond the edge stood up)."""
    spec = BUTTONS[name]
    pts = _grid(spec.head.radius, spec.height / 2).reshape(-1, 3)
    cam = pts @ T_cam_obj[:3, :3].T + T_cam_obj[:3, 3]
    if np.any(cam[:, 2] <= 1e-3):
        return None
    px = cam[:, :2] / cam[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    h, w = image_rgb.shape[:2]
    inside = (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] <= w - 1) & (px[:, 1] <= h - 1)
    if inside.mean() < MIN_IN_FRAME:
        return None
    if np.ptp(px[:, 0]) / max(RADII) < MIN_FACE_PX and np.ptp(px[:, 1]) / max(RADII) < MIN_FACE_PX:
        return None
    grid = px.reshape(len(RADII), TURNS, 2).astype(np.float32)
    sampled = cv2.remap(image_rgb, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR).astype(np.float32) / 255.0
    sampled[~inside.reshape(len(RADII), TURNS)] = np.nan
    return sampled


@cache
def _turned(name: str) -> np.ndarray:
    """The design at every turn, flattened: (TURNS, samples); row k reads it k samples further round."""
    d = design_samples(name)
    rows = np.stack([np.roll(d, -k, axis=1).ravel() for k in range(TURNS)])
    rows.setflags(write=False)
    return rows


def _misfit(observed: np.ndarray, name: str) -> np.ndarray:
    """RMS residual of observed ~ a * design + b at every turn of the design, (TURNS,), in closed form,
    over the samples inside the image (NaN: outside). A turn permutes the design's samples, so over
    the whole face its mean and variance are the same at every turn; over part of it they are not,
    and are taken per turn."""
    o = observed.ravel().astype(np.float64)
    D = _turned(name)
    seen = ~np.isnan(o)
    if seen.all():  # the whole face, as most are: one mean and variance serve every turn
        md, vd = np.full(TURNS, D[0].mean()), np.full(TURNS, D[0].var())
    else:
        o, D = o[seen], D[:, seen]
        md, vd = D.mean(axis=1), D.var(axis=1)
    mo, vo = float(o.mean()), float(o.var())
    flat = vd < 1e-12
    vd = np.where(flat, 1.0, vd)
    cov = np.clip(D @ o / o.size - md * mo, 0.0, None)  # a > 0: a design's negative is not the design
    return np.where(flat, np.sqrt(vo), np.sqrt(np.clip(vo - cov**2 / vd, 0.0, None)))


def read_face(image_rgb: np.ndarray, K: np.ndarray, T_cam_obj: np.ndarray, candidates: tuple[str, ...]):
    """The face of a look-alike at pose `T_cam_obj` read against `candidates` (catalogue look-alikes),
    or None when it cannot be sampled."""
    observed = face_samples(image_rgb, K, T_cam_obj, candidates[0])
    if observed is None:
        return None
    fits = {name: _misfit(observed, name) for name in candidates}
    best = {name: int(np.argmin(f)) for name, f in fits.items()}
    residuals = {name: float(fits[name][best[name]]) for name in candidates}
    order = sorted(residuals, key=residuals.get)
    contrast = residuals[order[1]] / max(residuals[order[0]], 1e-6) if len(order) > 1 else float("inf")
    evidence = float(np.nanstd(observed)) / max(residuals[order[0]], 1e-6)  # the flat fit's misfit
    # the design read k samples further round matches: the button is turned by -k steps from its pose
    turn = -best[order[0]] * 2 * np.pi / TURNS
    return FaceReading(order[0], float(turn), residuals, float(contrast), evidence)


# a look-alike's body, the dark grey both share (catalogue body_rgba 0.18, 0.18, 0.2), as the cell's
# renders show it: HSV value (0-255) within BODY_VALUE, saturation at most BODY_SATURATION. On the
# fresh near AR set of seed 23, every lying look-alike found with its face turned away had a median
# value of 28-57 and saturation 14-47 over its silhouette; a blue cap, a yellow puck or a grey plate
# is coloured or lighter, and beyond the image's region of interest the composite is black
BODY_VALUE = (10, 80)
BODY_SATURATION = 100
MIN_BODY_SHARE = 0.7  # of a silhouette's pixels inside the image: less, and the body is not what is there


def body_share(image_rgb: np.ndarray, K: np.ndarray, T_cam_obj: np.ndarray, name: str) -> float:
    """The share of look-alike `name`'s silhouette at `T_cam_obj` (the hull of its cylinders' rims) whose
    pixels show the body's dark grey (BODY_VALUE, BODY_SATURATION); 0 where none of it is in the image.
    A look-alike whose face is turned away shows only its body, so its outline and its colour are all
    that says a look-alike is there: the edges alone fit a lying button's outline onto a blue cap's or
    a grey plate's (the untrained look-alikes' test set: 191 such fits in 200 images, 7 of them
    body-coloured)."""
    spec = BUTTONS[name]
    ring = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    rims = [
        np.column_stack(
            [c.radius * np.cos(ring), c.radius * np.sin(ring), np.full(ring.size, c.z + end * c.length / 2)]
        )
        for c in spec.parts
        for end in (-1, 1)
    ]
    cam = np.concatenate(rims) @ T_cam_obj[:3, :3].T + T_cam_obj[:3, 3]
    if np.any(cam[:, 2] <= 1e-3):
        return 0.0
    px = np.round(cam[:, :2] / cam[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]).astype(np.int32)
    # only the silhouette's box, clipped to the image, is converted: the search asks this of several
    # poses an image, and converting the whole 1280 x 720 frame made a call 1.13 ms instead of 0.17
    h, w = image_rgb.shape[:2]
    x0, y0 = np.clip(px.min(0), 0, [w, h])
    x1, y1 = np.clip(px.max(0) + 1, 0, [w, h])
    if x1 <= x0 or y1 <= y0:
        return 0.0
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(px - [x0, y0]), 1)
    hsv = cv2.cvtColor(np.ascontiguousarray(image_rgb[y0:y1, x0:x1]), cv2.COLOR_RGB2HSV)[mask > 0]
    if not len(hsv):
        return 0.0
    value, saturation = hsv[:, 2], hsv[:, 1]
    body = (value >= BODY_VALUE[0]) & (value <= BODY_VALUE[1]) & (saturation <= BODY_SATURATION)
    return float(np.mean(body))
