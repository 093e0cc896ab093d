"""Reading a BOP dataset written by `teachcell dataset generate` into training samples.

Classes are the dataset's own object ids in order (from `models/models_info.json`); symmetric
classes (any BOP symmetry entry) are trained with the nearest-point loss. The region of interest is
the dataset's placement box (from `dataset.json`) in the table frame, with room for the objects'
height; scene_camera.json carries the camera-to-table transform each background's marker gave.
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import cv2
import numpy as np
import trimesh

from perception import bop
from perception.posenet.geometry import GREY, Warp, colour_augment, frame_warp, project, roi_warp
from perception.posenet.presets import Preset

ROI_PAD = 0.03  # m around the placement box: objects overhang their centre's box
ROI_HEIGHT = 0.07  # m above the table: the tallest part (safety button standing on a slot) is lower
MIN_VISIBLE = 0.15  # objects less visible than this are not trained on
# A part counts as a target when at least this share of its full box lies in the network's input
# (and in the image, where an edge cut has moved the image's edge in); one less in view is neither
# target nor background: its anchors are ignored, so the network is never taught that a part the
# image's edge cuts is not there
MIN_BOX_IN_VIEW = 0.5
# Edge cut: fresh near images lose most of their parts to the image's edge (a part with under 90 %
# of its box in the image is missed 13 times as often as one wholly in it, session 20), and the
# generator cuts few. With this chance a training image has one or two of its borders moved in by 5
# to 25 % of its size and filled as the warp pads outside the image, so the network meets many more
# cut parts, drawn exactly as the real edge draws them (two epochs at 0.4 gained nothing measurable on
# fresh near sets: EXPERIMENTS.md, session 20)
EDGE_CUT_RANGE = (0.05, 0.25)
# The scale augmentation moves only the object's centre in depth (t_z / s), a rigid stand-in for the
# image zoom: a point dz off the centre's depth and u pixels off the principal point lands off by about
# u (s - 1) dz / z. At EfficientPose's 0.7-1.3 that is 3-4 input pixels for a part at the edge of this
# camera's view (measured against the warped masks in tests/test_posenet.py); 0.85-1.15 halves it.
# The region-of-interest crop already takes out the camera's distance, so little range is lost.
SCALE_RANGE = (0.85, 1.15)
MEAN = np.array([0.485, 0.456, 0.406], np.float32) * 255
STD = np.array([0.229, 0.224, 0.225], np.float32) * 255
_SCALE, _OFFSET = 1.0 / STD, -MEAN / STD


class DatasetError(ValueError):
    pass


@dataclass(frozen=True)
class ClassInfo:
    """What the network's classes are: names, BOP ids, diameters (m), symmetry, model points (m)."""

    names: tuple[str, ...]
    obj_ids: tuple[int, ...]
    diameters: tuple[float, ...]
    symmetric: tuple[bool, ...]

    def to_dict(self) -> dict:
        return {
            "names": list(self.names),
            "obj_ids": list(self.obj_ids),
            "diameters": list(self.diameters),
            "symmetric": list(self.symmetric),
        }

    @classmethod
    def from_dict(cls, d: dict) -> ClassInfo:
        return cls(tuple(d["names"]), tuple(d["obj_ids"]), tuple(d["diameters"]), tuple(d["symmetric"]))

    def points(self, n: int, seed: int = 0) -> np.ndarray:
        """(C, n, 3) model points per class (m), from the catalogue models the dataset was made from."""
        out = []
        for name in self.names:
            mesh = bop.model_mesh(name)
            pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
            out.append(np.asarray(pts, np.float32))
        return np.stack(out)


@cache
def hull_vertices(name: str) -> np.ndarray:
    """The model's convex-hull vertices (m): its full 2D box is the box of their projection."""
    return np.asarray(bop.model_mesh(name).convex_hull.vertices, float)


def cut_by_image(box, hw: tuple[int, int]) -> bool:
    """Whether a box (x0, y0, x1, y1, px) reaches beyond an image of size `hw` (height, width): the
    part it frames is cut by the image's edge."""
    h, w = hw
    return bool(box[0] < 0 or box[1] < 0 or box[2] > w or box[3] > h)


def hull_box(name: str, T_cam_obj: np.ndarray, K: np.ndarray) -> np.ndarray:
    """The full 2D box (x0, y0, x1, y1 px) of the model at `T_cam_obj`: what the network is trained to
    predict, and what a pose is held against."""
    px = project(K, T_cam_obj, hull_vertices(name))
    return np.r_[px.min(0), px.max(0)]


def class_info(root: Path) -> ClassInfo:
    info_file = Path(root) / "models" / "models_info.json"
    if not info_file.exists():
        raise DatasetError(
            f"{root}: no models/models_info.json; is this a BOP dataset from `teachcell dataset generate`?"
        )
    info = json.loads(info_file.read_text())
    ids = sorted(int(k) for k in info)
    names_of = {}
    for i in ids:
        with contextlib.suppress(KeyError):  # reported just below, with every id that is unknown
            names_of[i] = bop.name_of_id(i)
    unknown = [i for i in ids if i not in names_of]
    if unknown:
        known = sorted(bop.OBJ_IDS.values())
        raise DatasetError(f"{root}: object ids {unknown} are not in teachcell's catalogue (shipped: {known})")
    return ClassInfo(
        tuple(names_of[i] for i in ids),
        tuple(ids),
        tuple(info[str(i)]["diameter"] / 1000.0 for i in ids),
        tuple(bool(info[str(i)].get("symmetries_discrete") or info[str(i)].get("symmetries_continuous")) for i in ids),
    )


def region_box(x: tuple[float, float], y: tuple[float, float]) -> tuple:
    """The box the roi preset frames for parts placed with centres in x by y (table frame, m): padded
    by what parts overhang their centres and tall enough for the tallest. The region is the setup's,
    not the network's: framing the setup's region keeps parts at the scale the network learned
    whatever the camera's distance (the depth head predicts depth per focal length, so a crop's zoom
    is told to it through the intrinsics)."""
    return (
        (x[0] - ROI_PAD, x[1] + ROI_PAD),
        (y[0] - ROI_PAD, y[1] + ROI_PAD),
        (0.0, ROI_HEIGHT),
    )


def roi_box(root: Path) -> tuple:
    """The region a dataset placed its objects in, as `region_box`: ((x0, x1), (y0, y1), (z0, z1)) m."""
    meta = json.loads((Path(root) / "dataset.json").read_text())
    pl = meta["config"]["placement"]
    return region_box(tuple(pl["x"]), tuple(pl["y"]))


@dataclass
class Instance:
    cls: int
    R: np.ndarray
    t: np.ndarray  # m
    visible: float


@dataclass
class Frame:
    rgb_path: Path
    K: np.ndarray
    T_cam_table: np.ndarray | None
    instances: list[Instance]
    scene: int
    im: int
    roi_box: tuple | None = None  # the region its dataset placed parts in (`region_box`)


def read_split(root: Path, split: str, classes: ClassInfo) -> list[Frame]:
    root = Path(root)
    folder = root / split
    if not folder.is_dir():
        raise DatasetError(
            f"{root}: no {split}/ split (found: {', '.join(sorted(p.name for p in root.iterdir() if p.is_dir()))})"
        )
    index = {oid: i for i, oid in enumerate(classes.obj_ids)}
    region = roi_box(root) if (root / "dataset.json").is_file() else None
    frames = []
    for scene_dir in sorted(p for p in folder.iterdir() if p.is_dir()):
        cams, gts, infos = bop.read_scene(scene_dir)
        for im, cam in sorted(cams.items(), key=lambda kv: int(kv[0])):
            T = None
            if "cam_R_w2c" in cam:
                T = np.eye(4)
                T[:3, :3] = np.reshape(cam["cam_R_w2c"], (3, 3))
                T[:3, 3] = np.asarray(cam["cam_t_w2c"]) / 1000.0
            inst = [
                Instance(
                    index[g["obj_id"]],
                    np.reshape(g["cam_R_m2c"], (3, 3)),
                    np.asarray(g["cam_t_m2c"]) / 1000.0,
                    float(info.get("visib_fract", 1.0)),
                )
                for g, info in zip(gts.get(im, []), infos.get(im, []), strict=True)
            ]
            frames.append(
                Frame(
                    scene_dir / "rgb" / f"{int(im):06d}.jpg",
                    np.reshape(cam["cam_K"], (3, 3)),
                    T,
                    inst,
                    int(scene_dir.name),
                    int(im),
                    region,
                )
            )
    return frames


def warp_for(frame_K, T_cam_table, image_hw, preset: Preset, box, rng: np.random.Generator | None) -> Warp:
    rot, scale, jitter = 0.0, 1.0, None
    if rng is not None:
        rot = float(rng.uniform(-np.pi, np.pi)) if rng.random() < 0.5 else 0.0
        scale = float(rng.uniform(*SCALE_RANGE))
        jitter = rng.uniform([-0.05, -0.05, -0.1], [0.05, 0.05, 0.1])
    if preset.roi:
        if T_cam_table is None:
            raise DatasetError(
                "the roi preset needs each image's camera-to-table transform (cam_R_w2c in scene_camera)"
            )
        return roi_warp(frame_K, T_cam_table, box, preset.input_hw, rot, scale, jitter, image_hw)
    return frame_warp(frame_K, image_hw, preset.input_hw, rot, scale)


def to_tensor_layout(image_rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 -> normalised (3, H, W) float32, one plane at a time: a sixth of the time of the
    whole-array form and its three float temporaries (a millisecond of every frame the plugin reads)."""
    out = np.empty((3, *image_rgb.shape[:2]), np.float32)
    for c in range(3):
        np.multiply(image_rgb[..., c], _SCALE[c], out=out[c], dtype=np.float32)
        out[c] += _OFFSET[c]
    return out


def dataset_roots(data) -> list[Path]:
    """One dataset folder or several (a list, or one string of paths joined by commas): a network for
    two camera distances learns from both sets at once, each frame cropped to its own set's region."""
    if isinstance(data, (str, Path)):
        data = str(data).split(",")
    roots = [Path(d) for d in data]
    if not roots:
        raise DatasetError("no dataset folder given")
    return roots


def same_classes(roots: list[Path]) -> ClassInfo:
    """The classes of several datasets, which must be one catalogue in one order: the heads have one
    output per class, so a set with other objects cannot share a network with the rest."""
    infos = [class_info(r) for r in roots]
    for r, info in zip(roots[1:], infos[1:], strict=True):
        if info.obj_ids != infos[0].obj_ids:
            raise DatasetError(
                f"{r}: objects {list(info.names)} differ from {roots[0]}'s {list(infos[0].names)}; "
                "datasets trained together need the same objects"
            )
    return infos[0]


class PoseDataset:
    """Samples for torch's DataLoader: normalised image, K', and per object class, R, t, box.

    `root` may name several datasets (`dataset_roots`); with the roi preset each frame is cropped to
    its own dataset's placement region unless one `box` is given for all."""

    def __init__(
        self,
        root,
        split: str,
        preset: Preset,
        classes: ClassInfo,
        augment: bool,
        seed: int = 0,
        box: tuple | None = None,
        edge_cut: float = 0.0,
    ):
        self.frames = [f for r in dataset_roots(root) for f in read_split(r, split, classes)]
        if not self.frames:
            raise DatasetError(f"{root}/{split}: no images")
        self.preset, self.classes, self.augment, self.seed = preset, classes, augment, seed
        self.box = box
        self.edge_cut = edge_cut
        if preset.roi and box is None and any(f.roi_box is None for f in self.frames):
            raise DatasetError(f"{root}: the roi preset needs each dataset's dataset.json (its placement region)")
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.frames)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def sample(self, i: int) -> dict:
        f = self.frames[i]
        bgr = cv2.imread(str(f.rgb_path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DatasetError(f"cannot read {f.rgb_path}")
        rng = np.random.default_rng([self.seed, self.epoch, i]) if self.augment else None
        edge = None
        if rng is not None and self.edge_cut and rng.random() < self.edge_cut:
            edge = edge_cut(bgr.shape[:2], rng)
            bgr = fill_outside(bgr, edge)
        box = (self.box or f.roi_box) if self.preset.roi else None
        warp = warp_for(f.K, f.T_cam_table, bgr.shape[:2], self.preset, box, rng)
        img = cv2.cvtColor(warp.image(bgr, self.preset.input_hw), cv2.COLOR_BGR2RGB)
        if rng is not None:
            img = colour_augment(img, rng)
        K2 = warp.K(f.K)
        H, W = self.preset.input_hw
        view = np.array([[0, 0], [W, 0], [W, H], [0, H]], np.float32)
        if edge is not None:  # the input's rectangle and the moved edge, as the network sees them
            x0, y0, x1, y1 = edge
            corners = np.array([[x0, y0, 1], [x1, y0, 1], [x1, y1, 1], [x0, y1, 1]], float) @ warp.matrix.T
            _, view = cv2.intersectConvexConvex(view, corners[:, :2].astype(np.float32))
        # where what is left of the image lies outside the crop, no part is in view
        instances = f.instances if view is not None else []
        cls, Rs, ts, boxes, ignore = [], [], [], [], []
        for inst in instances:
            if inst.visible < MIN_VISIBLE:
                continue
            R, t = warp.pose(inst.R, inst.t)
            if t[2] <= 0.05:
                continue
            px = project(K2, np.r_[np.c_[R, t], [[0, 0, 0, 1]]], hull_vertices(self.classes.names[inst.cls]))
            x0, y0, x1, y1 = full = np.r_[px.min(0), px.max(0)]  # as `hull_box`
            seen = _box_in_view(full, (W, H)) if edge is None else _box_in_polygon(px, view)
            if seen is None:
                continue
            cx, cy = (K2[0, 0] * t[0] / t[2] + K2[0, 2], K2[1, 1] * t[1] / t[2] + K2[1, 2])
            area = (seen[2] - seen[0]) * (seen[3] - seen[1])
            if not (0 <= cx < W and 0 <= cy < H) or area < MIN_BOX_IN_VIEW * (x1 - x0) * (y1 - y0):
                ignore.append(seen)
                continue
            cls.append(inst.cls)
            Rs.append(R)
            ts.append(t)
            boxes.append(seen)
        return {
            "image": to_tensor_layout(img),
            "K": K2.astype(np.float32),
            "cls": np.asarray(cls, np.int64),
            "R": np.asarray(Rs, np.float32).reshape(-1, 3, 3),
            "t": np.asarray(ts, np.float32).reshape(-1, 3),
            "boxes": np.asarray(boxes, np.float32).reshape(-1, 4),
            "ignore": np.asarray(ignore, np.float32).reshape(-1, 4),
            "index": i,
        }

    def __getitem__(self, i: int) -> dict:
        return self.sample(i)


def edge_cut(hw: tuple[int, int], rng: np.random.Generator) -> tuple[int, int, int, int]:
    """The image's rectangle (x0, y0, x1, y1 px) with one or two of its borders, drawn at random, moved
    in by EDGE_CUT_RANGE of its size: where a camera aimed a little elsewhere would have stopped."""
    h, w = hw
    rect = [0, 0, w, h]
    for side in rng.choice(4, size=int(rng.integers(1, 3)), replace=False):
        cut = rng.uniform(*EDGE_CUT_RANGE) * (w if side % 2 == 0 else h)
        rect[side] = int(round(rect[side] + cut)) if side < 2 else int(round(rect[side] - cut))
    return tuple(rect)


def fill_outside(bgr: np.ndarray, rect: tuple[int, int, int, int]) -> np.ndarray:
    """`bgr` with everything outside `rect` filled as the warp fills what lies beyond the image."""
    x0, y0, x1, y1 = rect
    out = np.empty_like(bgr)
    out[:] = GREY
    out[y0:y1, x0:x1] = bgr[y0:y1, x0:x1]
    return out


def _box_in_view(full: np.ndarray, wh: tuple[int, int]) -> list[float] | None:
    """A full box (x0, y0, x1, y1) clipped to the input (0, 0, W, H); None where nothing is left."""
    x0, y0, x1, y1 = full
    W, H = wh
    box = [max(x0, 0.0), max(y0, 0.0), min(x1, W), min(y1, H)]
    return box if box[2] > box[0] and box[3] > box[1] else None


def _box_in_polygon(px: np.ndarray, polygon: np.ndarray) -> list[float] | None:
    """The box of what of a silhouette hull (its projected vertices `px`, input px) lies inside a
    convex `polygon`; None where nothing does."""
    hull = cv2.convexHull(px.astype(np.float32))[:, 0]
    area, inside = cv2.intersectConvexConvex(hull, polygon)
    if area <= 0 or inside is None:
        return None
    inside = inside.reshape(-1, 2)
    return [float(v) for v in (*inside.min(0), *inside.max(0))]


def collate(samples: list[dict]) -> dict:
    import torch

    n = max(1, max(len(s["cls"]) for s in samples))
    B = len(samples)
    out = {
        "image": torch.from_numpy(np.stack([s["image"] for s in samples])),
        "K": torch.from_numpy(np.stack([s["K"] for s in samples])),
        "cls": torch.full((B, n), -1, dtype=torch.long),
        "R": torch.zeros(B, n, 3, 3),
        "t": torch.zeros(B, n, 3),
        "boxes": torch.zeros(B, n, 4),
        "ignore": [torch.from_numpy(s["ignore"]) for s in samples],
        "index": torch.tensor([s["index"] for s in samples]),
    }
    for b, s in enumerate(samples):
        g = len(s["cls"])
        if g:
            out["cls"][b, :g] = torch.from_numpy(s["cls"])
            out["R"][b, :g] = torch.from_numpy(s["R"])
            out["t"][b, :g] = torch.from_numpy(s["t"])
            out["boxes"][b, :g] = torch.from_numpy(s["boxes"])
    return out
