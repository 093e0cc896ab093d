"""Augmented-reality dataset generation: backgrounds -> placement -> render -> composite -> BOP.

Each image `i` is made from its own seed (`[seed, i]`) and background, so images can be made in any
order, in parallel, and again after a kill: a finished image leaves a record in `.records/`, a
re-run with the same arguments skips it, and the scene files are assembled from the records at the
end, giving the same dataset as an uninterrupted run. Splits are by background, so no test image
shares a background with a training image.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from domains.buttons.catalogue import BOARDS, BUTTONS, LOOK_ALIKES
from perception import bop
from perception.backgrounds import Background
from perception.placement import PlacementConfig, PlacementLog, place_objects
from perception.render import ObjectRenderer, full_mask, random_light, silhouette_px, window_of
from perception.visibility import face_readable

OBJECT_SETS = {
    "buttons": ["board2", "board3", "red_button", "arrow_button", "safety_button"],
    "screws": ["m6x30_hex", "m8x16_round", "m8x25_socket", "m8x50_socket"],
}
DECOYS = {"buttons": (), "screws": ("m4x40_countersunk",)}  # rendered, never labelled
LABELS = {"buttons": [*OBJECT_SETS["buttons"], "unknown_button"], "screws": OBJECT_SETS["screws"]}
SPLITS = ("train", "val", "test")


def object_set(text: str) -> tuple[list[str], tuple[str, ...], list[str]]:
    """(objects placed, unlabelled decoys, labels) of `--objects`: a set name, catalogue objects, or
    both joined by '+' or ',' (e.g. `buttons+bracket`, with `bracket` added by `teachcell objects add`)."""
    from domains import catalogues

    names: list[str] = []
    decoys: list[str] = []
    labels: list[str] = []
    for token in (t.strip() for t in re.split(r"[+,]", text) if t.strip()):
        if token in OBJECT_SETS:
            new, dec, lab = OBJECT_SETS[token], DECOYS[token], LABELS[token]
        elif catalogues.is_known(token) and token != bop.UNKNOWN:
            new, dec, lab = [token], (), [token]
        else:
            raise ValueError(
                f"--objects: unknown set or object {token!r}; sets: {', '.join(OBJECT_SETS)}; "
                f"objects: {', '.join(catalogues.SPECS)} and those added with `teachcell objects add`"
            )
        names += [n for n in new if n not in names]
        decoys += [d for d in dec if d not in decoys]
        labels += [n for n in lab if n not in labels]
    if not names:
        raise ValueError(f"--objects: nothing named in {text!r}; sets: {', '.join(OBJECT_SETS)}")
    return names, tuple(decoys), labels


@dataclass
class DatasetConfig:
    objects: str = "buttons"
    n: int = 100
    seed: int = 0
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)  # fractions of backgrounds
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    noise_sigma: float = 2.0  # grey levels of sensor noise on the composite
    source: str = ""  # how the backgrounds were obtained, for the record
    mode: str = "ar"  # "ar": placed on the photographed table; "dr": free in 6D over random shapes
    decoys: str = ""  # more catalogue objects to place and render, never labelled (comma-separated)


def decoy_names(text: str) -> tuple[str, ...]:
    """The `--decoys` objects: catalogue names, comma- or plus-separated; an unknown one is an error."""
    from domains import catalogues

    names = tuple(t.strip() for t in re.split(r"[+,]", text or "") if t.strip())
    bad = [n for n in names if not catalogues.is_known(n) or n == bop.UNKNOWN]
    if bad:
        raise ValueError(f"--decoys: unknown object {bad[0]!r}; objects: {', '.join(catalogues.SPECS)}")
    return names


def split_of_backgrounds(n_backgrounds: int, fractions, seed: int) -> list[str]:
    """A split name per background; at least one background in every split when there are three."""
    order = np.random.default_rng([seed, 7]).permutation(n_backgrounds)
    n_val = max(1, round(fractions[1] * n_backgrounds)) if n_backgrounds >= 3 else 0
    n_test = max(1, round(fractions[2] * n_backgrounds)) if n_backgrounds >= 3 else 0
    out = ["train"] * n_backgrounds
    for j, b in enumerate(order):
        if j < n_val:
            out[b] = "val"
        elif j < n_val + n_test:
            out[b] = "test"
    return out


_RENDERERS: dict[tuple[str, ...], ObjectRenderer] = {}


def _renderer(names: list[str]) -> ObjectRenderer:
    """One private pybullet client per worker process and object set, made on first use."""
    key = tuple(names)
    if key not in _RENDERERS:
        _RENDERERS[key] = ObjectRenderer(names)
    return _RENDERERS[key]


_NOISE: dict[tuple, np.ndarray] = {}


def _noise_bank(shape: tuple[int, ...], sigma: float, seed: int) -> np.ndarray:
    """Gaussian sensor noise on a field twice the image's size, drawn once per process; each image
    takes its own window of it at a seeded offset (a million distinct windows at 1280 x 720), since
    drawing a fresh field cost 9 ms an image, the largest item after rendering and encoding."""
    key = (tuple(shape), sigma, seed)
    if key not in _NOISE:
        cv2.setRNGSeed(int(np.random.default_rng([seed, 13]).integers(2**31)))
        field = np.empty((2 * shape[0], 2 * shape[1], *shape[2:]), np.int16)
        cv2.randn(field, 0, sigma)
        _NOISE.clear()
        _NOISE[key] = field
    return _NOISE[key]


def make_image(i: int, background: Background, config: DatasetConfig) -> dict:
    """Place, render and composite image `i`; returns its record (poses in the camera frame)."""
    rng = np.random.default_rng([config.seed, i])
    names, decoys, _ = object_set(config.objects)
    decoys = decoys + tuple(d for d in decoy_names(config.decoys) if d not in decoys and d not in names)
    log = PlacementLog()
    if config.mode == "ar":
        placed = place_objects(names, rng, config.placement, log, decoys)
    else:
        placed = free_6d(names, rng) + free_6d(list(decoys), rng, labelled=False)
    k = background.intrinsics
    poses, labels = {}, {}
    for p in placed:
        cam = background.table @ p.on_surface
        if not centre_in_view(cam, k):
            log.failures += 1  # outside this photo's view
            continue
        poses[p.name] = cam
        labels[p.name] = p.label
    renderer = _renderer(names + list(decoys))
    rgb, seg = renderer.render(poses, k, random_light(rng))
    image = background.image.copy()
    drawn = seg >= 0
    cv2.copyTo(rgb, drawn.astype(np.uint8), image)  # composite through the render's mask
    if config.noise_sigma > 0:
        bank = _noise_bank(image.shape, config.noise_sigma, config.seed)
        dy, dx = (int(rng.integers(n)) for n in np.subtract(bank.shape[:2], image.shape[:2]) + 1)
        image = cv2.add(image, bank[dy : dy + image.shape[0], dx : dx + image.shape[1]], dtype=cv2.CV_8U)
    body_of_pixel = np.where(drawn, seg & ((1 << 24) - 1), -1)  # the low 24 bits hold the body id
    visible = {name: body_of_pixel == renderer.bodies[name] for name in poses}
    objects, unknown = label_objects(poses, labels, visible, k)
    slots = {}
    for p in placed:
        if p.name in BOARDS and p.name in poses:
            for s in BOARDS[p.name].slot_names:
                slots[s] = None
    for p in placed:
        if p.slot is not None and p.slot in slots and p.name in poses:
            slots[p.slot] = p.name
    return {"image": image, "objects": objects, "slots": slots, "placement": asdict(log), "unknown": unknown}


def centre_in_view(camera_to_object: np.ndarray, k) -> bool:
    """Whether an object's centre lies in the image, at least 5 cm in front of the camera: the parts a
    generator labels (one cut by the border still is, by its visible mask)."""
    uv = k.project(camera_to_object[:3, 3][None])[0]
    return camera_to_object[2, 3] > 0.05 and 0 <= uv[0] < k.width and 0 <= uv[1] < k.height


def label_objects(poses: dict, labels: dict, visible_of: dict, k) -> tuple[list[dict], dict[str, int]]:
    """Each object's record for `write_image`: its label (a look-alike whose face cannot be read becomes
    `unknown_button`), camera-frame pose, visible mask (`visible_of`, from the render) and full mask.
    Returns the records and why look-alikes were relabelled."""
    objects = []
    windows = {name: window_of({name: cam}, k) for name, cam in poses.items()}
    unknown: dict[str, int] = {}
    for name, cam in poses.items():
        visible = visible_of[name]
        if name in LOOK_ALIKES and labels[name]:
            spec = BUTTONS[name]
            readable, why = face_readable(cam, spec.face_centre, spec.head.radius, k, visible)
            if not readable:  # a look-alike whose design cannot be read is only "a button"
                labels[name] = bop.UNKNOWN
                unknown[why] = unknown.get(why, 0) + 1
        w = windows[name] or (0, 0, k.width, k.height)
        alone = all(o == name or not _overlap(w, windows[o]) for o in poses)
        # Nothing else projects near it: what was drawn of it is all of it (and the same pixels the
        # render drew). Otherwise its silhouette is rasterised from the mesh.
        full = visible.copy() if alone else full_mask(name, cam, k)
        objects.append(
            {
                "name": name,
                "label": labels[name],
                "pose": cam.tolist(),
                "full": full,
                "visible": visible,
                "window": w,
                "silhouette_px": silhouette_px(name, cam, k),
            }
        )
    return objects, unknown


def free_6d(names: list[str], rng: np.random.Generator, labelled: bool = True) -> list:
    """Domain-randomised placement: every object at a random orientation, 0.25-0.6 m in front of the
    camera, anywhere in a cone that keeps it in view; poses are in the camera frame (the background's
    `table` is the identity), overlaps allowed as in a pile."""
    from scipy.spatial.transform import Rotation

    from perception.placement import Placed

    out = []
    for name in names:
        z = rng.uniform(0.25, 0.6)
        xy = rng.uniform(-0.35, 0.35, 2) * z
        R = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = R, [xy[0], xy[1] * 0.6, z]
        out.append(Placed(name, name if labelled else "", pose, "free"))
    return out


def random_background(k, rng: np.random.Generator, shapes: int = 60) -> np.ndarray:
    """A fully synthetic background: random textured rectangles, discs and lines on a random base."""
    img = np.empty((k.height, k.width, 3), np.uint8)
    img[:] = rng.integers(0, 256, 3)
    for _ in range(shapes):
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        x, y = int(rng.integers(0, k.width)), int(rng.integers(0, k.height))
        size = int(rng.integers(10, k.width // 4))
        kind = rng.integers(3)
        if kind == 0:
            cv2.rectangle(img, (x, y), (x + size, y + int(rng.integers(10, k.height // 3))), colour, -1)
        elif kind == 1:
            cv2.circle(img, (x, y), size // 2, colour, -1)
        else:
            cv2.line(
                img,
                (x, y),
                (int(rng.integers(0, k.width)), int(rng.integers(0, k.height))),
                colour,
                int(rng.integers(1, 12)),
            )
    texture = rng.standard_normal((k.height // 8, k.width // 8, 3)).astype(np.float32) * 25
    return np.clip(img + cv2.resize(texture, (k.width, k.height)), 0, 255).astype(np.uint8)


def random_backgrounds(k, n: int, seed: int) -> list[Background]:
    """Backgrounds for the domain-randomised mode (no table: poses are camera-frame)."""
    rng = np.random.default_rng([seed, 11])
    return [Background(random_background(k, rng), k, np.eye(4), f"random shapes {i}", 0.0) for i in range(n)]


def write_image(out: Path, split: str, scene: int, im: int, result: dict) -> dict:
    folder = out / split / f"{scene:06d}"
    bop.atomic_write_jpg(folder / "rgb" / f"{im:06d}.jpg", cv2.cvtColor(result["image"], cv2.COLOR_RGB2BGR))
    gts, infos = [], []
    for g, obj in enumerate(o for o in result["objects"] if o["label"]):
        bop.atomic_write_mask(folder / "mask" / f"{im:06d}_{g:06d}.png", obj["full"])
        bop.atomic_write_mask(folder / "mask_visib" / f"{im:06d}_{g:06d}.png", obj["visible"])
        gts.append(bop.gt_entry(obj["label"], np.array(obj["pose"])))
        x0, y0, x1, y1 = obj["window"]  # both masks lie inside it: count and box on the crop
        full, visible = obj["full"][y0:y1, x0:x1], obj["visible"][y0:y1, x0:x1]
        n_in, n_vis = int(np.count_nonzero(full)), int(np.count_nonzero(visible))
        # BOP's counts: the whole silhouette (beyond the image border too), the part of it in the image
        n_all = max(n_in, obj["silhouette_px"])  # the render's in-image count can exceed the rasteriser's
        infos.append(
            {
                "bbox_obj": _shift(bop.bbox(full), x0, y0),
                "bbox_visib": _shift(bop.bbox(visible), x0, y0),
                "px_count_all": n_all,
                "px_count_valid": n_in,
                "px_count_visib": n_vis,
                "visib_fract": n_vis / n_all if n_all else 0.0,
            }
        )
    return {
        "gt": gts,
        "gt_info": infos,
        "slots": result["slots"],
        "placement": result["placement"],
        "unknown": result["unknown"],
        "names": [o["name"] for o in result["objects"] if o["label"]],
    }


def _overlap(a, b) -> bool:
    return b is not None and a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _shift(box: list[int], x0: int, y0: int) -> list[int]:
    return box if box[0] < 0 else [box[0] + x0, box[1] + y0, box[2], box[3]]


class _Worker:
    def __init__(self, out: Path, backgrounds: list[Background], splits: list[str], config: DatasetConfig):
        self.out, self.backgrounds, self.splits, self.config = out, backgrounds, splits, config

    def __call__(self, i: int) -> int:
        b = i % len(self.backgrounds)
        im = i // len(self.backgrounds)
        record = write_image(self.out, self.splits[b], b, im, make_image(i, self.backgrounds[b], self.config))
        record.update(
            {
                "index": i,
                "split": self.splits[b],
                "scene": b,
                "im": im,
                "cam_K": self.backgrounds[b].intrinsics.K.ravel().tolist(),
                "table": self.backgrounds[b].table.tolist(),
            }
        )
        bop.atomic_write_json(self.out / ".records" / f"{i:07d}.json", record)
        return i


_ADOPTED: list = []


def _adopt(work) -> None:
    _ADOPTED[:] = [work]


def _run_adopted(i: int) -> int:
    return _ADOPTED[0](i)


def generate(
    out: str | Path,
    backgrounds: list[Background],
    config: DatasetConfig,
    skipped: list[tuple[str, str]] = (),
    workers: int = 1,
) -> dict:
    """Write (or finish writing) the dataset; returns its summary (also `out/dataset.json`)."""
    out = Path(out)
    if not backgrounds:
        raise ValueError("no usable backgrounds: every photo was skipped (see the reasons listed)")
    out.mkdir(parents=True, exist_ok=True)
    bop.write_models(out / "models", object_set(config.objects)[2])
    bop.atomic_write_json(out / "camera.json", bop.camera_json(backgrounds[0].intrinsics))
    splits = split_of_backgrounds(len(backgrounds), config.split, config.seed)
    todo = [i for i in range(config.n) if not (out / ".records" / f"{i:07d}.json").exists()]
    work = _Worker(out, backgrounds, splits, config)
    with tqdm(total=config.n, initial=config.n - len(todo), desc="dataset", unit="img") as bar:
        if workers > 1 and todo:
            from multiprocessing import get_context

            # the worker (with every background photo) reaches the processes through fork, once: handed
            # to imap it would be pickled into every task, 110 MB a task for 40 photos at 1280 x 720
            with get_context("fork").Pool(workers, initializer=_adopt, initargs=(work,)) as pool:
                for _ in pool.imap_unordered(_run_adopted, todo, chunksize=2):
                    bar.update()
        else:
            for i in todo:
                work(i)
                bar.update()
    return assemble(out, backgrounds, splits, config, skipped)


def assemble(out: Path, backgrounds, splits, config: DatasetConfig, skipped) -> dict:
    """Scene files from the per-image records, deterministically ordered."""
    records = [json.loads((out / ".records" / f"{i:07d}.json").read_text()) for i in range(config.n)]
    counts = write_scene_files(out, records)
    summary = {
        "images": config.n,
        "images_per_split": counts,
        "backgrounds": len(backgrounds),
        "backgrounds_per_split": {s: splits.count(s) for s in SPLITS},
        **label_counts(records),
        "skipped_photos": [{"file": f, "reason": why} for f, why in skipped],
        "config": {**asdict(config), "split": list(config.split)},
        "marker_reprojection_px": [round(b.marker_error_px, 3) for b in backgrounds],
        "marker_pose_error_vs_truth": _marker_errors(backgrounds),
    }
    bop.atomic_write_json(out / "dataset.json", summary)
    preview(out, records[: min(12, len(records))])
    return summary


def write_scene_files(out: Path, records: list[dict]) -> dict[str, int]:
    """The BOP scene files (camera, gt, gt_info, semantic gt) of every scene folder, from the per-image
    records; returns the images per split. Shared by every generator that writes `write_image` records."""
    scenes: dict[tuple[str, int], list[dict]] = {}
    for r in records:
        scenes.setdefault((r["split"], r["scene"]), []).append(r)
    counts = {s: 0 for s in SPLITS}
    for (split, scene), rs in sorted(scenes.items()):
        folder = out / split / f"{scene:06d}"
        rs.sort(key=lambda r: r["im"])
        cams, gts, infos, sem = {}, {}, {}, {}
        for r in rs:
            table = np.array(r["table"])
            cams[str(r["im"])] = {
                "cam_K": r["cam_K"],
                "depth_scale": 1.0,
                "cam_R_w2c": table[:3, :3].ravel().tolist(),
                "cam_t_w2c": (table[:3, 3] * 1000).tolist(),
            }
            gts[str(r["im"])] = r["gt"]
            infos[str(r["im"])] = r["gt_info"]
            sem[str(r["im"])] = {"slots": r["slots"]}
        bop.atomic_write_json(folder / "scene_camera.json", cams)
        bop.atomic_write_json(folder / "scene_gt.json", gts)
        bop.atomic_write_json(folder / "scene_gt_info.json", infos)
        bop.atomic_write_json(folder / "scene_semantic_gt.json", sem)
        counts[split] += len(rs)
    return counts


def label_counts(records: list[dict]) -> dict:
    """How often each label was written, and the placement and unknown-relabel tallies."""
    placement = {k: sum(r["placement"][k] for r in records) for k in ("attempts", "resamples", "failures")}
    unknown = {why: sum(r.get("unknown", {}).get(why, 0) for r in records) for why in ("angle", "occluded", "small")}
    labels: dict[str, int] = {}
    for r in records:
        for g in r["gt"]:
            name = bop.name_of_id(g["obj_id"])
            labels[name] = labels.get(name, 0) + 1
    return {"labels": labels, "placement": placement, "unknown_button_because": unknown}


def _marker_errors(backgrounds) -> dict | None:
    """For captured backgrounds: how far the marker-derived table pose is from simulator truth."""
    from domains import pose as P

    pairs = [P.error(b.table, b.table_truth) for b in backgrounds if b.table_truth is not None]
    if not pairs:
        return None
    mm = [d * 1000 for d, _ in pairs]
    deg = [float(np.degrees(r)) for _, r in pairs]
    return {
        "mean_mm": float(np.mean(mm)),
        "max_mm": float(np.max(mm)),
        "mean_deg": float(np.mean(deg)),
        "max_deg": float(np.max(deg)),
    }


def preview(out: Path, records: list[dict]) -> Path:
    """A mosaic of the first images with each labelled object's 3D box drawn."""
    from perception.camera import Intrinsics
    from perception.overlay import box_corners, draw_box

    tiles = []
    for r in records:
        img = cv2.imread(str(out / r["split"] / f"{r['scene']:06d}" / "rgb" / f"{r['im']:06d}.jpg"))
        K = np.array(r["cam_K"]).reshape(3, 3)
        k = Intrinsics(img.shape[1], img.shape[0], K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        for g in r["gt"]:
            name = bop.name_of_id(g["obj_id"])
            corners = box_corners(*bop.model_mesh(name).bounds)
            R = np.array(g["cam_R_m2c"]).reshape(3, 3)
            t = np.array(g["cam_t_m2c"]) / 1000
            uv = k.project(corners @ R.T + t).astype(int)
            colour = (0, 200, 255) if name == bop.UNKNOWN else (60, 220, 60)
            draw_box(img, uv, colour, 2)
            cv2.putText(img, name, tuple(uv[0]), cv2.FONT_HERSHEY_SIMPLEX, 0.6, colour, 2, cv2.LINE_AA)
        tiles.append(cv2.resize(img, (640, 360)))
    while len(tiles) % 3:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i : i + 3]) for i in range(0, len(tiles), 3)]
    path = out / "preview.png"
    bop.atomic_write_png(path, np.vstack(rows))
    return path
