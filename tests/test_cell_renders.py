"""Labelled full cell renders: what the simulator draws is what the labels say, the files are the BOP
layout the trainer reads (same classes and region as the AR data), and a killed run resumes to the
same dataset."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from app.cell_renders import RenderConfig, generate
from perception import bop

CONFIG = RenderConfig(scenes=3, views=2, seed=0, val_fraction=0.2)


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    out = tmp_path_factory.mktemp("renders")
    return out, generate(out, CONFIG)


def _scenes(out):
    return [s for split in ("train", "val", "test") for s in sorted((out / split).glob("*"))]


def test_labels_are_the_simulator_truth_drawn_in_the_image(renders):
    out, summary = renders
    assert summary["images"] == CONFIG.images and not summary["skipped_scenes"]
    assert sum(summary["images_per_split"].values()) == CONFIG.images
    assert {"board2", "board3", "safety_button"} <= set(summary["labels"])
    seen = 0
    for scene in _scenes(out):
        cams, gts, infos = bop.read_scene(scene)
        for im, gt in gts.items():
            K = np.array(cams[im]["cam_K"]).reshape(3, 3)
            image = cv2.imread(str(scene / "rgb" / f"{int(im):06d}.jpg"))
            assert image.shape == (720, 1280, 3)
            names = {bop.name_of_id(g["obj_id"]) for g in gt}
            assert len(gt) == 5 and {"board2", "board3"} <= names
            for g, (entry, gi) in enumerate(zip(gt, infos[im], strict=True)):
                visible = cv2.imread(str(scene / "mask_visib" / f"{int(im):06d}_{g:06d}.png"), 0) > 0
                full = cv2.imread(str(scene / "mask" / f"{int(im):06d}_{g:06d}.png"), 0) > 0
                assert gi["px_count_visib"] == int(visible.sum()) > 50
                assert np.all(full[visible])  # what is seen of a part lies inside its silhouette
                name = bop.name_of_id(entry["obj_id"])
                pts = np.asarray(bop.model_mesh(name).sample(300, seed=0))
                R, t = np.array(entry["cam_R_m2c"]).reshape(3, 3), np.array(entry["cam_t_m2c"]) / 1000
                uv = (K @ (pts @ R.T + t).T).T
                uv = np.round(uv[:, :2] / uv[:, 2:]).astype(int)
                # the labelled pose projects onto the pixels the simulator drew for that body
                grow = np.ones((3, 3), np.uint8)  # a pixel of rounding at the rim
                drawn = cv2.dilate(visible.astype(np.uint8), grow) > 0
                on_drawn = drawn[uv[:, 1], uv[:, 0]].mean()
                assert (cv2.dilate(full.astype(np.uint8), grow) > 0)[uv[:, 1], uv[:, 0]].mean() > 0.99, (name, im)
                assert on_drawn > 0.97 * gi["visib_fract"] - 0.05, (name, im, on_drawn, gi["visib_fract"])
                seen += 1
    assert seen == 5 * CONFIG.images


def test_the_trainer_reads_it_with_the_ar_classes_and_region(renders):
    pytest.importorskip("torch")
    from perception.posenet.data import class_info, read_split, roi_box

    out, _ = renders
    classes = class_info(out)
    assert "unknown_button" in classes.names and len(classes.names) == 6
    frames = read_split(out, "train", classes) + read_split(out, "val", classes)
    assert len(frames) == CONFIG.images and all(f.T_cam_table is not None for f in frames)
    (x0, x1), (y0, y1), _ = roi_box(out)
    assert x0 < 0.05 < 0.31 < x1 and y0 < 0.09 < 0.57 < y1
    for f in frames:  # every part lies in the region the trainer crops, in the table (marker) frame
        for inst in f.instances:
            p = np.linalg.solve(f.T_cam_table, np.r_[inst.t, 1.0])[:3]
            assert x0 <= p[0] <= x1 and y0 <= p[1] <= y1, p


def test_a_killed_run_resumes_to_the_same_dataset(tmp_path, renders):
    out, _ = renders
    again = tmp_path / "again"
    generate(again, CONFIG)
    (again / ".records" / "000001.done").unlink()  # lose a scene's work
    for rec in (again / ".records").glob("000001_*.json"):
        rec.unlink()
    summary = generate(again, CONFIG)
    assert summary["images"] == CONFIG.images
    for scene in _scenes(out):
        other = again / scene.parent.name / scene.name
        assert json.loads((scene / "scene_gt.json").read_text()) == json.loads((other / "scene_gt.json").read_text())
        for jpg in (scene / "rgb").glob("*.jpg"):
            assert np.array_equal(cv2.imread(str(jpg)), cv2.imread(str(other / "rgb" / jpg.name)))
