"""Labelled full cell renders: the other way to make training data, to weigh against AR compositing.

Each scene is a seeded random cell (`app.scene.random_scene`, physics-settled, the arm in view as the
cell camera sees it), photographed from `views` camera poses jittered around the cell camera exactly as
the AR generator's `--capture N --distance cell` backgrounds are, under the cell's own light, with the
same sensor noise the AR composites get. Labels come from simulator truth: poses, visible masks from
the segmentation render, full masks from the mesh, look-alikes relabelled `unknown_button` by the same
face rule. The output is the same BOP layout `teachcell train` reads, split by scene (no scene's views
in two splits). Seeds start at `SEED_BASE`, away from the benchmarks' held-out scenes (5000 on).

Like the AR generator it resumes: a finished scene leaves its records, a re-run does the rest.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from app.cell import Cell
from app.judge import truth_state
from app.scene import SceneError, cell_region, random_scene
from domains.buttons.catalogue import BOARDS
from perception import bop
from perception.backgrounds import jittered_cell_pose
from perception.dataset import (
    centre_in_view,
    label_counts,
    label_objects,
    object_set,
    preview,
    write_image,
    write_scene_files,
)

SEED_BASE = 20_000


@dataclass
class RenderConfig:
    scenes: int = 100
    views: int = 4
    seed: int = 0
    noise_sigma: float = 2.0  # grey levels, as the AR composites
    val_fraction: float = 0.1
    test_fraction: float = 0.0  # the held-out judge is bench/posenet's cell scenes

    @property
    def images(self) -> int:
        return self.scenes * self.views


def split_of(scene: int, config: RenderConfig) -> str:
    """Split of a scene from a low-discrepancy sequence (golden-ratio steps): the fractions hold even
    for a handful of scenes, and adding scenes never moves the earlier ones."""
    u = (scene * 0.6180339887498949 + config.seed * 0.7548776662466927) % 1.0
    if u < config.test_fraction:
        return "test"
    return "val" if u < config.test_fraction + config.val_fraction else "train"


def _slots(cell: Cell) -> dict[str, str | None]:
    """slot -> the button truly seated in it, from the judge's truth state."""
    slots: dict[str, str | None] = {s: None for b in BOARDS for s in BOARDS[b].slot_names}
    for atom in truth_state(cell):
        if atom.predicate == "is_button_in_slot":
            slots[atom.args[1]] = atom.args[0]
    return slots


def render_scene(scene: int, config: RenderConfig) -> list[dict]:
    """The `views` images of one seeded scene, as `perception.dataset.make_image` returns them."""
    seed = SEED_BASE + config.seed * 100_000 + scene
    rng = np.random.default_rng([config.seed, scene])
    spec = random_scene(seed)
    spec = replace(spec, camera=replace(spec.camera, noise_sigma=config.noise_sigma, blur_sigma=0.0))
    results = []
    with Cell(spec) as cell:
        k = spec.camera.intrinsics
        slots = _slots(cell)
        # drawn as `perception.backgrounds.capture` draws its `cell` photos
        for view, pose in enumerate(jittered_cell_pose(spec.camera, rng) for _ in range(config.views)):
            frame = cell.render(camera_pose=pose, segmentation=True, rng=np.random.default_rng([seed, view]))
            to_camera = np.linalg.inv(pose)
            poses, labels, visible = {}, {}, {}
            for name in spec.object_names:
                T = to_camera @ cell.pose(name)
                if not centre_in_view(T, k):
                    continue
                poses[name], labels[name] = T, name
                visible[name] = frame.segmentation == cell.bodies[name]
            objects, unknown = label_objects(poses, labels, visible, k)
            results.append(
                {
                    "image": frame.rgb,
                    "objects": objects,
                    "slots": {s: b for s, b in slots.items() if any(s in BOARDS[x].slot_names for x in poses)},
                    "placement": {"attempts": 1, "resamples": 0, "failures": len(spec.object_names) - len(poses)},
                    "unknown": unknown,
                    "table": (to_camera @ cell.marker_pose()).tolist(),
                    "K": k.K.ravel().tolist(),
                }
            )
    return results


class _Worker:
    def __init__(self, out: Path, config: RenderConfig):
        self.out, self.config = out, config

    def __call__(self, scene: int) -> int:
        split = split_of(scene, self.config)
        try:
            views = render_scene(scene, self.config)
        except SceneError as exc:  # a seed whose parts cannot be laid out: recorded, not fatal
            views, why = [], str(exc)
        else:
            why = ""
        for im, result in enumerate(views):
            record = write_image(self.out, split, scene, im, result)
            record.update({"split": split, "scene": scene, "im": im, "cam_K": result["K"], "table": result["table"]})
            bop.atomic_write_json(self.out / ".records" / f"{scene:06d}_{im:03d}.json", record)
        bop.atomic_write_json(self.out / ".records" / f"{scene:06d}.done", {"views": len(views), "skipped": why})
        return scene


def generate(out: str | Path, config: RenderConfig, workers: int = 1) -> dict:
    """Write (or finish writing) the render dataset; returns its summary (also `out/dataset.json`)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bop.write_models(out / "models", object_set("buttons")[2])  # the AR set's classes, unknown_button too
    intrinsics = random_scene(SEED_BASE).camera.intrinsics
    bop.atomic_write_json(out / "camera.json", bop.camera_json(intrinsics))
    todo = [s for s in range(config.scenes) if not (out / ".records" / f"{s:06d}.done").exists()]
    work = _Worker(out, config)
    with tqdm(total=config.scenes, initial=config.scenes - len(todo), desc="cell renders", unit="scene") as bar:
        if workers > 1 and todo:
            from multiprocessing import get_context

            with get_context("spawn").Pool(workers) as pool:
                for _ in pool.imap_unordered(work, todo):
                    bar.update()
        else:
            for s in todo:
                work(s)
                bar.update()
    records = [json.loads(p.read_text()) for p in sorted((out / ".records").glob("*_*.json"))]
    records = [r for r in records if r["scene"] < config.scenes]
    skipped = [
        {"scene": s, "reason": d["skipped"]}
        for s in range(config.scenes)
        if (d := json.loads((out / ".records" / f"{s:06d}.done").read_text()))["skipped"]
    ]
    counts = write_scene_files(out, records)
    summary = {
        "kind": "full cell renders (sim), labels from simulator truth",
        "images": len(records),
        "images_per_split": counts,
        "scenes": config.scenes,
        **label_counts(records),
        "skipped_scenes": skipped,
        # the table-frame region the parts lie in: `teachcell train` crops its region of interest from it
        "config": {**asdict(config), "placement": dict(zip(("x", "y"), cell_region(), strict=True))},
    }
    bop.atomic_write_json(out / "dataset.json", summary)
    preview(out, records[: min(12, len(records))])
    return summary
