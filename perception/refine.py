"""Edge alignment: a network's pose, once on the table, slid and turned until the model's edges lie on
the image's edges.

After the support prior a part on the table has three unknowns left, x, y and the turn about the
table's normal, and the network gets them to a few millimetres; a hole has 0.5 mm of clearance. The
image holds better: a board's top outline, its hole rims and its near sides, a button's face rim, are
sharp edges against the table. They are sampled as 3D points on the model; the image's Canny edges
become a distance field (pixels to the nearest edge, truncated so an occluded stretch costs a bounded
amount); the pose is searched coarse to fine over planar moves for the least mean distance. Only the
image, the intrinsics and the markers' table frame are used.
"""

from __future__ import annotations

import math
from functools import cache

import cv2
import numba
import numpy as np
from scipy.spatial.transform import Rotation

from domains import catalogues
from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS, LOOK_ALIKES, UNKNOWN_BUTTON

TRUNCATE_PX = 6.0
SAMPLE_M = 0.002  # spacing of edge points along straight edges
# (half-range m, step m, half-turn rad, turn step rad), coarse to fine; a board's whole half-turn is
# searched (it is symmetric by 180 degrees), since the network's yaw can be tens of degrees off
BOARD_STAGES = (
    (0.015, 0.003, np.radians(90), np.radians(5)),
    (0.003, 0.0006, np.radians(5), np.radians(1)),
    (0.0008, 0.0002, np.radians(1), np.radians(0.25)),
)
BUTTON_STAGES = ((0.01, 0.002, 0.0, 0.0), (0.002, 0.0004, 0.0, 0.0), (0.0005, 0.0001, 0.0, 0.0))
# a button lying on its side: the network's yaw for it says little, so the whole turn is searched
LYING_STAGES = (  # the first from each of twelve starting turns 30 degrees apart, the rest from the best
    (0.008, 0.002, np.radians(10), np.radians(10)),
    (0.003, 0.001, np.radians(6), np.radians(2)),
    (0.001, 0.00025, np.radians(2), np.radians(0.5)),
)
# `EdgeAligner.lying_alternatives`: this many of the coarse stage's next-best starting turns, each at least
# LYING_APART from the fit's heading (nearer, it is the fit's own basin)
LYING_ALTERNATIVES = 3
LYING_APART = np.radians(20)
SEATED_STAGES = ((0.002, 0.0005, 0.0, 0.0),)  # the slot fixes a seated button up to the board's own error
# a board moved with the buttons in its slots (`EdgeAligner.board_holding`): from where it was fitted and
# from where the buttons' detected centres put it, a few mm of slack for the centres' own error
HOLDING_STAGES = (
    (0.006, 0.001, np.radians(4), np.radians(1)),
    (0.001, 0.0002, np.radians(1), np.radians(0.25)),
)
# Telling the boards' lengths apart (`EdgeAligner.board_length`): the other length is fitted only where,
# slid by the half-length difference along the board and not searched, it already comes within
# LENGTH_TRY_PX of the fitted one's mean edge distance, and it wins by LENGTH_MARGIN_PX or more. Every
# board renamed on 200 near AR images already came 0.18 px or more below unsearched; at 0.3 px the fit
# runs for 8 % of the cell set's boards (50 % at 1 px), and the frame rate is unchanged.
LENGTH_TRY_PX = 0.3
LENGTH_MARGIN_PX = 0.2
# px: a board outline left this far from the image's edges has found no board (fits of boards in view
# run 0.3-3.6 px, the truncation is 6): its length is not read from them (two near AR images of one
# background renamed a detection 0.3 m off the table, fitting 5.1 px, and so hid the board it named)
BOARD_SEEN_PX = 4.0
# px: a board's fit this poor is searched again from further starts (`_board_restarts`). Boards in view
# fit at 0.3-1.1 px; of those missed on fresh near data (seed 23), some were left at 1.5-1.8 px where
# the true pose fitted 0.96-0.98, which 2.0 (the threshold until session 40) never searched again
BOARD_RETRY_PX = 1.2
# m: a restart's fit is taken only this near the network's centre. Slid a whole pitch and searched, a
# start can wander 65 mm, and on a board in full view it found a pose 59 mm off that fitted the edges
# better than the poor first fit (0.83 against 1.52 px; the truth 0.59): fresh near seed 24, where the
# unbounded restarts lost more boards than they found (31 missed against 26 in the 51 images they changed;
# bounded, 14)
BOARD_RESTART_REACH_M = 0.035
OCCLUSION_DEPTH_M = 0.001  # a point this far behind an occluder's surface is hidden by it
PART_RADIUS_M = 0.04  # every button's model points lie within this of its frame's origin (the occlusion's bound)
# px: a board is an occluder only where its edges hold it this well (95-97 % of the near AR splits'
# rightly named boards fit within it; a board misplaced by its fit, at 3-5 px, hid a safety button
# standing clear of the true board and lost it)
OCCLUDER_FIT_PX = 2.0
MIN_IN_FRAME = 0.25  # a pose with fewer of its edge points in the image is not judged (costs the truncation)
# A button tipped in its hole rather than seated (`EdgeAligner.tipped`): the opening fingers once walked
# the safety button 6 mm up its hole and tipped it 37 degrees (bench/solve insert_one seed 67), and the
# slot rule read it seated. Its head is searched over tilts about every horizontal axis (TIPPED_TILTS x
# TIPPED_DIRECTIONS), the centre raised by TIPPED_RISES and slid over a lateral grid, then refined.
TIPPED_TILTS = np.radians(np.arange(8.0, 57.0, 4.0))
TIPPED_DIRECTIONS = np.radians(np.arange(0.0, 360.0, 15.0))
TIPPED_RISES = np.arange(0.002, 0.0141, 0.003)  # m, the centre above its seated height
TIPPED_REACH, TIPPED_STEP = 0.010, 0.0025  # m, the lateral grid about the seat
# the refinement about the coarse best: (half-range, step) of tilt and direction (rad) and of each
# coordinate of the centre (m)
TIPPED_FINE = ((np.radians(3.0), np.radians(1.0)), (np.radians(8.0), np.radians(2.0)), (0.0015, 0.0005))


def edge_field(image_rgb: np.ndarray) -> np.ndarray:
    """Pixels to the nearest image edge, truncated at TRUNCATE_PX (float32, image size)."""
    blurred = cv2.GaussianBlur(image_rgb, (0, 0), 1.0)
    edges = np.zeros(image_rgb.shape[:2], np.uint8)
    for c in range(3):  # any channel's edge: the grey boards differ from the brown table in hue, not in grey
        edges |= cv2.Canny(np.ascontiguousarray(blurred[..., c]), 30, 90)
    return np.minimum(cv2.distanceTransform(255 - edges, cv2.DIST_L2, 3), TRUNCATE_PX)


def _segment(a, b) -> np.ndarray:
    return np.linspace(a, b, _steps(float(np.linalg.norm(np.subtract(b, a)))))


def _circle(radius: float, z: float, n: int = 48) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(t), radius * np.sin(t), np.full(n, z)])


@cache
def board_edges(name: str) -> tuple[np.ndarray, tuple[tuple[np.ndarray, np.ndarray], ...]]:
    """(points always in view: top outline and hole rims, ((a side's outward normal, its bottom and
    vertical edge points), ...)) in the board frame."""
    spec = BOARDS[name]
    sx, sy, sz = (v / 2 for v in spec.size)
    corners = [(-sx, -sy), (sx, -sy), (sx, sy), (-sx, sy)]
    pairs = list(zip(corners, corners[1:] + corners[:1], strict=True))
    top = [_segment((*a, sz), (*b, sz)) for a, b in pairs]
    rims = [
        _circle(spec.hole_radius + spec.chamfer, sz) + off[:3, 3] * [1, 1, 0] for off in spec.slot_offsets().values()
    ]
    normals = ([0, -1, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0])
    sides = tuple(
        (
            np.array(n, float),
            np.vstack([_segment((*a, -sz), (*b, -sz)), _segment((*a, -sz), (*a, sz)), _segment((*b, -sz), (*b, sz))]),
        )
        for (a, b), n in zip(pairs, normals, strict=True)
    )
    return np.vstack(top + rims), sides


@cache
def button_edges(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(the rim of a button's top face, the rim of its head's underside) in its frame."""
    head = catalogues.spec(name).parts[-1]
    return _circle(head.radius, head.z + head.length / 2), _circle(head.radius, head.z - head.length / 2)


def _button_points(name: str, pose: np.ndarray, camera: np.ndarray) -> np.ndarray:
    """The head's outline as the camera sees it: its face rim, the near half of its lower rim and its
    two sides. The face rim alone is not enough: on the black arrow button the face meets a black side
    with no edge, and the rim slid onto the head's strong lower outline instead, 8-10 mm off."""
    face, lower = button_edges(name)
    world = lower @ pose[:3, :3].T + pose[:3, 3]
    outward = (lower * [1.0, 1.0, 0.0]) @ pose[:3, :3].T
    near = np.einsum("ij,ij->i", outward, world - camera) < 0
    # the sides: the generators whose surface normal is perpendicular to the line of sight
    eye = np.linalg.solve(pose, np.r_[camera, 1.0])[:3]
    radius, reach = float(np.linalg.norm(face[0, :2])), float(np.linalg.norm(eye[:2]))
    sides = []
    if reach > radius:
        towards, spread = np.arctan2(eye[1], eye[0]), np.arccos(radius / reach)
        for angle in (towards + spread, towards - spread):
            rim = radius * np.array([np.cos(angle), np.sin(angle)])
            sides.append(_segment((*rim, lower[0, 2]), (*rim, face[0, 2])))
    return np.vstack([face, lower[near], *sides])


def body_outline(name: str, pose: np.ndarray, camera: np.ndarray) -> np.ndarray:
    """The edges a button of any pose shows the camera, every part of its body: each part's two side
    generators, and each rim point where a surface beside it faces the camera (an exposed end cap seen
    from its side, or the part's own side). Unlike `_button_points` (the head of a standing button) it
    holds the stem too, whose outline tells a lying button's head end from its foot. Self-occlusion is
    not modelled: a rim hidden behind the head costs a bounded amount, the same for every hypothesis.
    Vectorised over the rims (`_rims`): the lying search asks for twelve outlines a button."""
    rims, rim_end, rim_sign, rim_exposed, parts = _rims(name)
    eye = pose[:3, :3].T @ (camera - pose[:3, 3])  # the camera in the button frame
    cap_seen = rim_exposed & (rim_sign * (eye[2] - rim_end) > 0)
    side_seen = np.einsum("ij,ij->i", rims * [1.0, 1.0, 0.0], eye - rims) > 0
    out = [rims[cap_seen | side_seen]]
    reach = float(np.hypot(eye[0], eye[1]))
    towards = np.arctan2(eye[1], eye[0])
    for radius, heights in parts:
        if reach > radius:
            spread = np.arccos(radius / reach)
            for angle in (towards + spread, towards - spread):
                line = np.empty((len(heights), 3))
                line[:, 0], line[:, 1], line[:, 2] = radius * np.cos(angle), radius * np.sin(angle), heights
                out.append(line)
    return np.vstack(out)


@cache
def _rims(name: str):
    """Every rim of a button's parts as points (button frame), and per point its end's height, the
    side its cap faces (-1 down, +1 up) and whether that cap is exposed (no wider part on it); with
    each part's (radius, generator heights)."""
    parts = BUTTONS[name].parts
    pts, ends, signs, exposed = [], [], [], []
    for k, c in enumerate(parts):
        for end, sign in ((c.z - c.length / 2, -1.0), (c.z + c.length / 2, 1.0)):
            nxt = k + int(sign)
            covered = 0 <= nxt < len(parts) and parts[nxt].radius >= c.radius
            pts.append(_circle(c.radius, end, 32))
            ends += [end] * 32
            signs += [sign] * 32
            exposed += [not covered] * 32
    gens = tuple((c.radius, np.linspace(c.z - c.length / 2, c.z + c.length / 2, _steps(c.length))) for c in parts)
    return np.vstack(pts), np.array(ends), np.array(signs), np.array(exposed), gens


def _steps(length: float) -> int:
    return max(2, int(np.ceil(length / SAMPLE_M)) + 1)


def _board_points(name: str, pose: np.ndarray, camera: np.ndarray) -> np.ndarray:
    always, sides = board_edges(name)
    pts = [always]
    for normal, side in sides:  # a side's edges count only where the side faces the camera
        centre = pose[:3, :3] @ side.mean(axis=0) + pose[:3, 3]
        if np.dot(pose[:3, :3] @ normal, centre - camera) < 0:
            pts.append(side)
    return np.vstack(pts)


@numba.njit(parallel=True, cache=True, fastmath=True, nogil=True)
def _mean_distances(cam, shift, padded, w, h, fx, fy, cx, cy):  # pragma: no cover - compiled
    """Mean field value of every pose candidate: cam (turns, 3, points) in the camera frame for the
    unshifted candidate of each turn (coordinates apart, so that the loop loads each at unit stride:
    the interleaved (turns, points, 3) took 2.3x as long), shift (moves, 3) in the camera frame;
    -> (turns, moves).

    The mean is over the points that fall inside the image: a point beyond the image's edge says
    nothing about the pose, and costing it the truncation value pulled every part the edge cuts
    inwards (on the near AR split, buttons cut by the image's top edge landed 5-7 mm inside it). A
    candidate with fewer than MIN_IN_FRAME of its points inside costs the truncation value.

    One fused loop over candidates and points, where the array form made some twenty temporaries of
    turns x moves x points; a stage of a board search is about half a million projections. The loop
    over points has no branch (a point outside the image reads the border and counts nothing), in
    single precision with one division, so that it compiles to vector gathers: the boards' searches
    of one frame took 1.3x less time than the branching loop in double precision did."""
    turns, points = cam.shape[0], cam.shape[2]
    moves = shift.shape[0]
    out = np.empty((turns, moves), np.float64)
    fx32, fy32 = np.float32(fx), np.float32(fy)
    # + 1 for the border pixel, + 0.5 so that truncation rounds to the nearest pixel
    ox, oy = np.float32(cx + 1.5), np.float32(cy + 1.5)
    right, bottom = np.float32(w + 1), np.float32(h + 1)
    row = w + 2
    need = MIN_IN_FRAME * points
    for k in numba.prange(turns * moves):
        t, m = k // moves, k % moves
        sx, sy, sz = shift[m, 0], shift[m, 1], shift[m, 2]
        xs, ys, zs = cam[t, 0], cam[t, 1], cam[t, 2]
        acc = np.float32(0.0)
        seen = 0
        for n in range(points):
            z = zs[n] + sz
            inv = np.float32(1.0) / z
            u = fx32 * (xs[n] + sx) * inv + ox
            v = fy32 * (ys[n] + sy) * inv + oy
            inside = (
                (z > np.float32(1e-3)) & (u >= np.float32(1.0)) & (v >= np.float32(1.0)) & (u < right) & (v < bottom)
            )
            value = padded[np.int32(v) * row + np.int32(u) if inside else 0]
            acc += value if inside else np.float32(0.0)
            seen += 1 if inside else 0
        out[t, m] = acc / seen if seen >= need and seen > 0 else TRUNCATE_PX
    return out


def _turns(R: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """R turned about the table's normal by each angle: (turns, 3, 3). (For a flat board or an upright
    button, the part's own z; for a lying button, not.)"""
    c, s = np.cos(angles), np.sin(angles)
    Rz = np.zeros((len(angles), 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    return Rz @ R


def padded_field(field: np.ndarray) -> np.ndarray:
    """The field with one pixel of border holding the truncation value (a point that leaves the image
    costs the most), flattened for the search's look-ups."""
    return np.pad(field, 1, constant_values=TRUNCATE_PX).ravel().astype(np.float32)


def edge_fields(image_rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The image's `edge_field` and its `padded_field`: what an `EdgeAligner` searches."""
    field = edge_field(image_rgb)
    return field, padded_field(field)


def _costs(local, rotations, centre, offsets, T_cam_table, K, padded, hw) -> np.ndarray:
    """Mean edge distance of model points `local` for every candidate: each rotation (table frame)
    about `centre`, moved by each of the `offsets` (table frame); -> (rotations, offsets)."""
    A, b = T_cam_table[:3, :3], T_cam_table[:3, 3]
    # a stacked matmul: the einsum spelling of it took 14x longer on a board's 37 turns of 524 points
    cam = ((A @ rotations) @ local.T + (A @ centre + b)[:, None]).astype(np.float32)
    shift = (offsets @ A.T).astype(np.float32)
    return _mean_distances(
        cam, shift, padded, hw[1], hw[0], float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
    )


def _pose_cost(points, pose, T_cam_table, K, padded, hw) -> float:
    """The search's score of one pose (table frame): mean edge distance over its points in the image."""
    return float(_costs(points, pose[None, :3, :3], pose[:3, 3], np.zeros((1, 3)), T_cam_table, K, padded, hw)[0, 0])


def _search(points, pose, T_cam_table, K, padded, hw, stages, visible=None) -> tuple[np.ndarray, float, float]:
    """Best planar move of `pose` (table frame) for the points: (pose, mean distance before, after).
    `padded`: the image's `padded_field`, `hw` the image's height and width. `visible`: (points,
    pose) -> which of them the camera sees there (`EdgeAligner.visible`), asked again at each stage's
    start, since a move of a few mm takes points out from behind an occluder's edge or into it."""

    def seen(T: np.ndarray) -> np.ndarray:
        return points if visible is None else points[visible(points, T)]

    def costs(local: np.ndarray, rotations: np.ndarray, centre: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        return _costs(local, rotations, centre, offsets, T_cam_table, K, padded, hw)

    def cost_at(T: np.ndarray) -> float:
        return _pose_cost(seen(T), T, T_cam_table, K, padded, hw)

    start = cost_at(pose)
    best = pose.copy()
    for stage, (reach, step, turn_reach, turn_step) in enumerate(stages):
        sample = seen(best)[:: 3 if stage == 0 else 1]  # the coarse stage needs only every third point
        steps = np.arange(-reach, reach + 1e-12, step)
        x, y = np.meshgrid(steps, steps, indexing="ij")
        offsets = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
        turns = np.arange(-turn_reach, turn_reach + 1e-12, turn_step) if turn_step else np.zeros(1)
        # the grid holds the standstill (turn 0, no shift), so a stage never loses ground
        rotations = _turns(best[:3, :3], turns)
        values = costs(sample, rotations, best[:3, 3], offsets)
        t, m = np.unravel_index(int(np.argmin(values)), values.shape)
        still = int(np.argmin(np.abs(turns))), int(np.argmin(np.abs(offsets).sum(axis=1)))
        if values[t, m] >= values[still]:  # a tie (all of it beyond the image, say) is no reason to move
            t, m = still
        moved = np.eye(4)
        moved[:3, :3], moved[:3, 3] = rotations[t], best[:3, 3] + offsets[m]
        best = moved
    return best, start, cost_at(best)


def behind_boxes(points: np.ndarray, camera: np.ndarray, boxes) -> np.ndarray:
    """Which table-frame `points` lie behind one of the `boxes` ((table-frame pose, full size), a
    board's block) as the camera at `camera` sees them: the ray to the point enters the box at least
    OCCLUSION_DEPTH_M before reaching it. The slab test per box, in its frame; the box is shrunk by
    that depth so that points on its own faces (a seated button's collar on the board's top) stay seen."""
    hidden = np.zeros(len(points), bool)
    for pose, size in boxes:
        R, o = pose[:3, :3], pose[:3, 3]
        c = R.T @ (camera - o)
        d = (points - o) @ R - c  # ray direction to each point, box frame; the point is at s = 1
        half = np.asarray(size, float) / 2 - OCCLUSION_DEPTH_M
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-half - c) / d, (half - c) / d
        enter = np.nanmax(np.minimum(t1, t2), axis=1)
        leave = np.nanmin(np.maximum(t1, t2), axis=1)
        length = np.linalg.norm(d, axis=1)
        hidden |= (leave >= np.maximum(enter, 0.0)) & (enter * length < length - OCCLUSION_DEPTH_M)
    return hidden


def _may_hide(camera: np.ndarray, centre: np.ndarray, radius: float, pose: np.ndarray, size) -> bool:
    """Whether a box (pose, full size) can hide any of a part within `radius` of `centre`, by bounding
    spheres: it must not lie wholly beyond the part, and its cone from the camera must meet the part's.
    Plain floats: the search asks this a hundred times a frame, nearly always of a box far off."""
    px, py, pz = (float(v) for v in centre - camera)
    bx, by, bz = (float(v) for v in pose[:3, 3] - camera)
    part_d, box_d = math.sqrt(px * px + py * py + pz * pz), math.sqrt(bx * bx + by * by + bz * bz)
    box_r = math.sqrt(sum(float(v) ** 2 for v in size)) / 2
    if part_d + radius < box_d - box_r:
        return False
    cos = (px * bx + py * by + pz * bz) / (part_d * box_d)
    reach = math.asin(min(1.0, box_r / box_d)) + math.asin(min(1.0, radius / part_d))
    return math.acos(max(-1.0, min(1.0, cos))) <= reach


def _board_restarts(fit: np.ndarray, pitch: float) -> list[np.ndarray]:
    """Where a poor board fit is searched again from (table frame): slid along its length half a slot
    pitch and a whole one either way, and turned a quarter about its centre, there and slid the same.
    A search settles where most of the holes meet: a whole pitch along with one hole off the board, or
    turned across it with two holes on its width. On fresh near AR data (seed 23, 400 images) half a
    pitch either way mended none of 16 boards missed; these starts (unbounded), 4, and lost 1."""
    starts = []
    for turn in (0.0, np.pi / 2):
        turned = fit @ P.make(rotation=P.rot_z(turn))
        for s in (0.0, pitch / 2, -pitch / 2, pitch, -pitch):
            if turn or s:
                starts.append(turned @ P.make((s, 0.0, 0.0)))
    return starts


def _body(label: str) -> str:
    """The catalogue body a label is drawn with: an unknown look-alike has the body they share."""
    return LOOK_ALIKES[0] if label == UNKNOWN_BUTTON else label


def _with_rotation(pose: np.ndarray, R: np.ndarray) -> np.ndarray:
    out = pose.copy()
    out[:3, :3] = R
    return out


class EdgeAligner:
    """Edge alignment in one image, for the support prior to call on each part it puts on the table."""

    def __init__(self, image_rgb: np.ndarray, K: np.ndarray, T_cam_table: np.ndarray, fields=None):
        """`fields`: the image's `edge_fields`, where the caller made them already (posenet makes them
        on the other core while the network runs)."""
        self.field, self.padded = edge_fields(image_rgb) if fields is None else fields
        self.image = image_rgb  # for a look-alike's face, which tells its resting hypotheses apart
        self.K, self.T_cam_table = K, T_cam_table
        self.camera = np.linalg.inv(T_cam_table)[:3, 3]
        self.log: list[dict] = []
        # the boards' blocks, once fitted (the support prior sets them before it places the buttons): a
        # button's edge points behind one are not in the image, and costing them pulled buttons lying
        # behind a board onto the board's own edges (near AR validation split, a look-alike 19 mm off)
        self.occluders: list[tuple[np.ndarray, tuple]] = []

    def board(self, label: str, pose: np.ndarray) -> np.ndarray:
        """A board lying flat, turned and slid onto its edges. A fit still worse than BOARD_RETRY_PX
        is searched again from `_board_restarts`, and the best fit within BOARD_RESTART_REACH_M of the
        network's centre kept: that centre can be 25-30 mm off and its heading 30-80 degrees, beyond
        the first stage's reach, and the search then settles where most holes meet, half or a whole
        pitch along, or turned across."""
        if label not in BOARDS or not P.stands(pose):
            return pose
        moved, before, after = self._board_search(label, pose)
        if after > BOARD_RETRY_PX:
            for start in _board_restarts(moved, BOARDS[label].pitch):
                found, _, cost = self._board_search(label, start)
                if cost < after and np.linalg.norm(found[:2, 3] - pose[:2, 3]) <= BOARD_RESTART_REACH_M:
                    moved, after = found, cost
        return self._note(label, pose, moved, before, after)

    def _board_search(self, label: str, start: np.ndarray) -> tuple[np.ndarray, float, float]:
        """A board searched from `start`, and its fine stages searched again with the sides that face
        the camera where it settled: (pose, cost at the start, cost there). A board's side edges count
        only where the side faces the camera (`_board_points`), and the first stage turns it up to 90
        degrees, so the sides chosen at the start are not those of the pose found. Scored with them, a
        restart turned a quarter fitted cell frames better than the right pose did (0.83 against 1.47
        px, a board2 1.1 mm off against 0.3), and every board fit above BOARD_RETRY_PX ran nine more
        searches for nothing (session 41). The first pass keeps its fine stages although they are
        searched again: with the coarse stage alone before the second pass, fresh near seed 23 fell
        from 98.88 to 98.79 % class-mean ADD-S, 5 of its board2s lost (session 42)."""
        settled, before, _ = self._search(_board_points(label, start, self.camera), start, BOARD_STAGES)
        found, _, after = self._search(_board_points(label, settled, self.camera), settled, BOARD_STAGES[1:])
        return found, before, after

    def board_length(self, label: str, pose: np.ndarray) -> tuple[str, np.ndarray, tuple | None]:
        """Which board a fitted board pose is, by its edges: (label, pose, the other length's fit as
        (label, pose, its mean edge distance less the winner's, px), or None where it was not fitted).
        The two boards are one grey block 110 and 160 mm long with holes 50 mm apart, and the network
        takes one for the other, most of all where the image's edge cuts the board (on the near AR
        split, 30 of the 33 boards the shipped net missed). Slid half the difference in length towards
        either end, the other board's outline lies on the same holes and sides; whichever shows the
        smaller mean edge distance over its points inside the image wins by LENGTH_MARGIN_PX (points
        beyond the edge say nothing about either length), else the network's label stands; so it does
        where the other's fit, too, is beyond BOARD_SEEN_PX (no board there to measure)."""
        if label not in BOARDS or not P.stands(pose):
            return label, pose, None
        own = self.in_frame_cost(_board_points(label, pose, self.camera), pose)
        best, alternative = (own, label, pose), None
        for other in BOARDS:
            if other == label:
                continue
            fit = self._other_length(label, other, pose, own + LENGTH_TRY_PX)
            if fit is None:
                continue
            fitted, cost = fit
            if cost < best[0] - LENGTH_MARGIN_PX and cost < BOARD_SEEN_PX:
                best = (cost, other, fitted)
            alternative = (other, fitted, cost - own)
        if best[1] != label:
            self.log.append({"label": label, "length_read": best[1], "edge_px": round(best[0], 3)})
            alternative = (label, pose, own - best[0])
        return best[1], best[2], alternative

    def other_length(self, label: str, pose: np.ndarray) -> tuple | None:
        """The other board's fit on a fitted board's holes, however it compares: (label, pose, its
        mean edge distance less this one's, px), as `board_length`'s alternative; None for a part that
        is no flat board."""
        if label not in BOARDS or not P.stands(pose):
            return None
        own = self.in_frame_cost(_board_points(label, pose, self.camera), pose)
        other = next(b for b in BOARDS if b != label)
        fitted, cost = self._other_length(label, other, pose, np.inf)
        return other, fitted, cost - own

    def _other_length(self, label: str, other: str, pose: np.ndarray, within: float) -> tuple | None:
        """Board `other` fitted from `pose` (board `label`'s fit) slid half the length difference
        towards either end, or left centred on it, where the best start, unsearched, costs `within` px
        or less: (pose, px). A cut board's fit shares one end with the true board, an uncut one's its
        centre: a board3 in full view, read board2, was fitted as a board2 on its middle, whose ends
        lay between the holes (near AR data, seed 23: its buttons left unseated, 10-12 mm off)."""
        half = (BOARDS[other].size[0] - BOARDS[label].size[0]) / 2
        starts = [pose @ P.make((s, 0.0, 0.0)) for s in (half, -half, 0.0)]  # along the board's length
        tried = [self.in_frame_cost(_board_points(other, T, self.camera), T) for T in starts]
        if not min(tried) <= within:
            return None
        start = starts[int(np.argmin(tried))]
        fitted, _, _ = self._search(_board_points(other, start, self.camera), start, BOARD_STAGES[1:])
        return fitted, self.in_frame_cost(_board_points(other, fitted, self.camera), fitted)

    def board_holding(self, label: str, pose: np.ndarray, buttons: list, shift: np.ndarray) -> np.ndarray:
        """A fitted board moved with the buttons standing in its slots, as one rigid body onto the
        edges of both. A board the image's edge cuts, or whose far end lies on the marker's white
        border, shows few edges along its length and can settle 10-20 mm along it, where its holes
        still meet the true ones (on the near AR test split, three clear buttons were seated in such a
        board's slots 12-18 mm from where they stood); the buttons' heads, standing clear above it,
        pin the slots. `buttons`: (label, seated pose) for each, table frame; `shift`: where their
        detected centres put their slots, less where the board puts them (table frame, m). Searched
        from the fitted pose with the buttons where it seats them, and from the pose `shift` moves it
        to with the buttons there and in the slots either side (a board that settled a slot pitch
        along, which fits the image's holes as well as the true one); the least joint edge distance
        wins, the standstill on a tie."""
        spec = BOARDS.get(label)
        if spec is None or not P.stands(pose) or not buttons:
            return pose
        slots_x = np.array([off[0, 3] for off in spec.slot_offsets().values()])
        pitch = float(np.min(np.diff(np.sort(slots_x))))
        board_points = _board_points(label, pose, self.camera)
        moved = pose.copy()
        moved[:2, 3] += shift[:2]
        seen = [(name, seated.copy()) for name, seated in buttons]
        for _, seated in seen:
            seated[:2, 3] += shift[:2]
        starts = [(pose, buttons)] + [(moved @ P.make((k * pitch, 0.0, 0.0)), seen) for k in (0, 1, -1)]
        found = []
        for start, held in starts:
            parts, inverse = [board_points], np.linalg.inv(start)
            for name, seated in held:
                rel = inverse @ seated
                if np.min(np.abs(slots_x - rel[0, 3])) > 0.002:  # beyond the board's slots
                    break
                parts.append(_button_points(_body(name), seated, self.camera) @ rel[:3, :3].T + rel[:3, 3])
            else:
                found.append(self._search(np.vstack(parts), start, HOLDING_STAGES))
        best = min(found, key=lambda f: f[2])
        self.log.append(
            {
                "label": label,
                "holding": len(buttons),
                "edge_px": [round(found[0][1], 3)] + [round(f[2], 3) for f in found],
                "moved_mm": round(float(np.linalg.norm(best[0][:3, 3] - pose[:3, 3]) * 1000), 3),
            }
        )
        return best[0] if best[2] < found[0][1] else pose

    def in_frame_cost(self, points: np.ndarray, pose: np.ndarray) -> float:
        """Mean edge distance (px) of model `points` at `pose` (table frame) over those that fall
        inside the image and past the occluders, as the search scores it (the truncation value when
        fewer than MIN_IN_FRAME of them do)."""
        seen = points[self.visible(points, pose)] if self.occluders else points
        return _pose_cost(seen, pose, self.T_cam_table, self.K, self.padded, self.field.shape)

    def button(self, label: str, pose: np.ndarray) -> np.ndarray:
        """A button standing on the table, slid onto its face rim."""
        model = _body(label)
        if model not in BUTTONS or not P.stands(pose):
            return pose
        return self._note(label, pose, *self._search(_button_points(model, pose, self.camera), pose, BUTTON_STAGES))

    def head_fit(self, label: str, pose: np.ndarray) -> tuple[np.ndarray, float]:
        """A standing button's head outline moved onto its edges from `pose`: (pose, mean edge px)."""
        found, _, after = self._search(_button_points(_body(label), pose, self.camera), pose, BUTTON_STAGES)
        return found, after

    def fit(self, label: str, name: str, pose: np.ndarray, whole_turn: bool = True) -> tuple[np.ndarray, float]:
        """One resting hypothesis of a button (table frame) moved onto its body's edges: (pose, mean
        edge distance in px). `name` "seated" is held near its slot; a lying pose searches the whole
        turn coarsely from twelve starts, each with the outline that start shows the camera (which rims
        face the camera changes as a lying button turns), and refines the best (only refines `pose`
        when not `whole_turn`)."""
        model = _body(label)

        def search(start: np.ndarray, stages) -> tuple[np.ndarray, float]:
            found, _, after = self._search(body_outline(model, start, self.camera), start, stages)
            return found, after

        if name == "seated":
            return search(pose, SEATED_STAGES)
        if P.stands(pose):
            return search(pose, BUTTON_STAGES)
        return search(self._lying_start(model, pose) if whole_turn else pose, LYING_STAGES[1:])

    def _search(self, points: np.ndarray, pose: np.ndarray, stages) -> tuple[np.ndarray, float, float]:
        """`_search` in this image, past the occluders."""
        visible = self.visible if self.occluders else None
        return _search(points, pose, self.T_cam_table, self.K, self.padded, self.field.shape, stages, visible)

    def body_cost(self, label: str, pose: np.ndarray) -> float:
        """Mean edge distance (px) of button `label`'s whole body outline at `pose` (table frame),
        unsearched: how well a placed or tried hypothesis already fits, as `fit` scores it."""
        return self.in_frame_cost(body_outline(_body(label), pose, self.camera), pose)

    def head_cost(self, label: str, pose: np.ndarray) -> float:
        """Mean edge distance (px) of a standing button's head outline at `pose` (table frame),
        unsearched, as `button` and `head_fit` score it."""
        return self.in_frame_cost(_button_points(_body(label), pose, self.camera), pose)

    def board_cost(self, label: str, pose: np.ndarray) -> float:
        """Mean edge distance (px) of board `label`'s outline at `pose` (table frame), as it is searched."""
        return self.in_frame_cost(_board_points(label, pose, self.camera), pose)

    def occlude(self, boards: dict) -> None:
        """Take the fitted `boards` (name -> table-frame pose) that fit their edges within
        OCCLUDER_FIT_PX as the occluders of every later search."""
        self.occluders = []  # a board's own fit is judged unoccluded
        self.occluders = [
            (pose, BOARDS[name].size) for name, pose in boards.items() if self.board_cost(name, pose) <= OCCLUDER_FIT_PX
        ]

    def visible(self, points: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Which model `points` of a button at `pose` (table frame) no occluder hides from the camera
        (PART_RADIUS_M bounds a button; the boards are final, and never asked about, once occluders)."""
        boxes = [b for b in self.occluders if _may_hide(self.camera, pose[:3, 3], PART_RADIUS_M, *b)]
        if not boxes or not len(points):
            return np.ones(len(points), bool)
        return ~behind_boxes(points @ pose[:3, :3].T + pose[:3, 3], self.camera, boxes)

    def _lying_start(self, model: str, pose: np.ndarray) -> np.ndarray:
        """The coarse stage's best pose over every starting turn (`_lying_starts`)."""
        return min(self._lying_starts(model, pose), key=lambda s: s[1])[0]

    def _lying_starts(self, model: str, pose: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """The coarse stage of a lying button's search in one compiled call: twelve starting turns 30
        degrees apart, each with its own outline (padded to one length by repeating points) and turned
        by the stage's steps, against every planar move. Returns each starting turn's best (pose, mean
        edge px)."""
        reach, step, turn_reach, turn_step = LYING_STAGES[0]
        starts = _turns(pose[:3, :3], np.radians(np.arange(0, 360, 30)))
        outlines = []
        for R in starts:
            start = _with_rotation(pose, R)
            outline = body_outline(model, start, self.camera)[::3]
            seen = self.visible(outline, start)
            outlines.append(outline[seen] if seen.any() else outline)
        n = max(len(o) for o in outlines)
        steps = np.arange(-turn_reach, turn_reach + 1e-12, turn_step)
        rotations = np.concatenate([_turns(R, steps) for R in starts])
        local = np.repeat(np.stack([np.resize(o, (n, 3)) for o in outlines]), len(steps), axis=0)
        grid = np.arange(-reach, reach + 1e-12, step)
        x, y = np.meshgrid(grid, grid, indexing="ij")
        offsets = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
        values = self._outline_costs(local, rotations, pose[:3, 3], offsets)
        per_start = values.reshape(len(starts), len(steps) * len(offsets))
        out = []
        for k, row in enumerate(per_start):
            t, m = divmod(int(np.argmin(row)), len(offsets))
            best = _with_rotation(pose, rotations[k * len(steps) + t])
            best[:3, 3] = pose[:3, 3] + offsets[m]
            out.append((best, float(row.min())))
        return out

    def lying_alternatives(
        self, label: str, name: str, pose: np.ndarray, count: int = LYING_ALTERNATIVES
    ) -> list[tuple[np.ndarray, float]]:
        """A lying button's next-best fits: the coarse stage's `count` best starting turns about `pose`
        (its fit as lying hypothesis `name`, table frame) other than the one it settled from, each
        refined by `fit` as it refines its best: [(pose, mean edge px)]. The coarse stage scores every
        third outline point on a 2 mm grid, and a lying look-alike's basin is narrow: on a fresh near
        AR set (seed 23, train split) seven lying arrows whose faces showed were fitted 80-110 degrees
        off, 5-10 mm away, while the true pose, refined, fitted their edges as well or better
        (1.26-2.11 px against 1.50-2.15). What a wrong fit leaves to tell is its face (`by_the_face`),
        which then asks for these."""
        heading = np.arctan2(pose[1, 2], pose[0, 2])  # a lying button's axis, seen from above

        def apart(start: np.ndarray) -> bool:
            return abs(np.angle(np.exp(1j * (np.arctan2(start[1, 2], start[0, 2]) - heading)))) > LYING_APART

        return self.lying_fits(label, name, pose, apart, count)

    def lying_fits(
        self, label: str, name: str, pose: np.ndarray, keep, count: int = LYING_ALTERNATIVES
    ) -> list[tuple[np.ndarray, float]]:
        """The coarse stage's `count` best starting turns about `pose` (table frame) that `keep` (a
        table-frame pose -> bool) accepts, each refined by `fit`: [(pose, mean edge px)], best start
        first. How a hypothesis the whole-turn search passed over is asked for by what it must show."""
        ranked = sorted(self._lying_starts(_body(label), pose), key=lambda s: s[1])
        kept = [start for start, _ in ranked if keep(start)][:count]
        return [self.fit(label, name, start, whole_turn=False) for start in kept]

    def _outline_costs(
        self, local: np.ndarray, rotations: np.ndarray, centre: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        """Mean edge distance of every candidate in one compiled call: outline `local[i]` (points,
        one length for all) turned by `rotations[i]` about `centre`, moved by each of the `offsets`
        (table frame); -> (rotations, offsets). Where each rotation shows its own outline, unlike
        `_costs`, which turns one."""
        A, b = self.T_cam_table[:3, :3], self.T_cam_table[:3, 3]
        cam = ((A @ rotations) @ local.transpose(0, 2, 1) + (A @ centre + b)[:, None]).astype(np.float32)
        shift = (offsets @ A.T).astype(np.float32)
        h, w = self.field.shape
        K = self.K
        return _mean_distances(
            cam, shift, self.padded, w, h, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
        )

    def tipped(self, label: str, seat: np.ndarray) -> tuple[np.ndarray, float]:
        """The best pose of button `label` tipped in the hole whose seated pose is `seat` (table frame),
        by its head outline (`_button_points`, as `head_cost` scores it): (pose, mean edge px). The head
        is a solid of revolution, so its turn about its own axis is not searched. Every candidate goes
        into one compiled call a stage (`_outline_costs`)."""
        model = _body(label)

        def tilted(R0: np.ndarray, tilts, directions) -> np.ndarray:
            axes = np.stack([np.cos(directions), np.sin(directions), np.zeros_like(directions)], axis=1)
            return Rotation.from_rotvec((tilts[:, None, None] * axes[None]).reshape(-1, 3)).as_matrix() @ R0

        def stage(rotations: np.ndarray, centre: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, float]:
            outlines = []
            for R in rotations:
                start = _with_rotation(seat, R)
                start[:3, 3] = centre
                outline = _button_points(model, start, self.camera)
                seen = self.visible(outline, start) if self.occluders else np.ones(len(outline), bool)
                outlines.append(outline[seen] if seen.any() else outline)
            n = max(len(o) for o in outlines)
            local = np.stack([np.resize(o, (n, 3)) for o in outlines])
            values = self._outline_costs(local, rotations, centre, offsets)
            r, m = np.unravel_index(int(np.argmin(values)), values.shape)
            best = _with_rotation(seat, rotations[r])
            best[:3, 3] = centre + offsets[m]
            return best, float(values[r, m])

        lateral = np.arange(-TIPPED_REACH, TIPPED_REACH + 1e-12, TIPPED_STEP)
        x, y, z = np.meshgrid(lateral, lateral, TIPPED_RISES, indexing="ij")
        coarse, _ = stage(
            tilted(seat[:3, :3], TIPPED_TILTS, TIPPED_DIRECTIONS),
            seat[:3, 3],
            np.column_stack([x.ravel(), y.ravel(), z.ravel()]),
        )
        (tilt_reach, tilt_step), (turn_reach, turn_step), (reach, step) = TIPPED_FINE
        axis = np.cross([0.0, 0.0, 1.0], coarse[:3, 2])
        tilt = math.asin(min(1.0, float(np.linalg.norm(axis))))
        heading = math.atan2(axis[1], axis[0])
        tilts = tilt + np.arange(-tilt_reach, tilt_reach + 1e-12, tilt_step)
        headings = heading + np.arange(-turn_reach, turn_reach + 1e-12, turn_step)
        grid = np.arange(-reach, reach + 1e-12, step)
        x, y, z = np.meshgrid(grid, grid, grid, indexing="ij")
        fine, _ = stage(
            tilted(seat[:3, :3], tilts[tilts > 0], headings),
            coarse[:3, 3],
            np.column_stack([x.ravel(), y.ravel(), z.ravel()]),
        )
        return fine, self.head_cost(label, fine)

    def _note(self, label, pose, moved, before, after) -> np.ndarray:
        shift = float(np.linalg.norm(moved[:3, 3] - pose[:3, 3]) * 1000)
        self.log.append({"label": label, "edge_px": [round(before, 3), round(after, 3)], "moved_mm": round(shift, 3)})
        return moved
