"""`teachcell eval`: a checkpoint on a BOP split, scored as the thesis's tables.

Per class: AP of 2D boxes (IoU >= 0.5); AD-S in mm over the detected instances, the estimate also
turned by the part's own symmetries (`perception.metrics.adi`); ADD-S accuracy (correct below 10 % of
the diameter, a missed instance counts as wrong); ADD accuracy for the asymmetric ones. Three pose
variants side by side: the network's raw poses, after the support prior (the table from the marker),
and after prior, edge alignment and resting-pose verification (what the plugin acts on; scored with
the labels it acts on: a board's length as its edges read it, with the one-of-each rule that the
generator's images and the cell's inventory share, and a look-alike whose pose hides its face, or puts
it beyond the image's edge, as `unknown_button`; so that variant's AP is its own). Writes
`metrics.json`, a BOP19 `results.csv` (prior poses) and overlay images with the acting poses and
labels (red) and the true (green) 3D boxes.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from perception import bop
from perception.metrics import add, adi, average_precision, iou
from perception.posenet.data import MIN_VISIBLE, cut_by_image, dataset_roots, hull_box, read_split
from perception.posenet.predict import PoseDetection, Predictor, draw_detections, model_sizes
from perception.posenet.resting import read_faces, table_poses
from perception.refine import EdgeAligner

# raw network poses; with the support prior; with the prior and edge alignment (what the plugin uses)
VARIANTS = ("raw", "prior", "edges")

POINTS = 1000


def _scores(rows: list[dict], classes, diameters, symmetric, keys=VARIANTS) -> dict:
    """rows: one per ground-truth instance or unmatched prediction -> per-class metrics for the pose
    variants `keys` the rows hold."""
    out = {}
    for c, name in enumerate(classes):
        truth = [r for r in rows if r["gt_cls"] == c]
        preds = [r for r in rows if r["pred_cls"] == c]
        ap = average_precision([r["score"] for r in preds], [r["gt_cls"] == c for r in preds], len(truth))
        matched = [r for r in truth if r["pred_cls"] == c]
        m = {"n": len(truth), "detected": len(matched), "ap": ap}
        for key in keys:
            ds = [r[f"adi_{key}"] for r in matched]
            m[f"ads_mm_{key}"] = float(np.mean(ds) * 1000) if ds else float("nan")
            m[f"adds_correct_{key}"] = sum(d < 0.1 * diameters[c] for d in ds) / len(truth) if truth else float("nan")
            if not symmetric[c]:
                da = [r[f"add_{key}"] for r in matched]
                m[f"add_correct_{key}"] = (
                    sum(d < 0.1 * diameters[c] for d in da) / len(truth) if truth else float("nan")
                )
        out[name] = m
    return out


def variant_summaries(rows: list[dict], rows_edges: list[dict], classes) -> dict:
    """The thesis's table rows for each pose variant: raw and prior scored with the network's labels,
    edges (what the plugin acts on) with the labels after `read_faces`, so its AP is its own."""
    names = list(classes.names)
    per_class = _scores(rows, names, classes.diameters, classes.symmetric, ("raw", "prior"))
    acted = _scores(rows_edges, names, classes.diameters, classes.symmetric, ("edges",))
    return {
        "raw": _summary(per_class, "raw"),
        "prior": _summary(per_class, "prior"),
        "edges": _summary(acted, "edges"),
    }


OCCLUDED_BELOW = 0.9  # visible fraction under which an instance in the image counts as occluded


def acting_misses(rows_edges: list[dict], classes) -> dict:
    """Where the acting poses go wrong, per kind of instance: cut by the image's edge, occluded (less
    than OCCLUDED_BELOW of it visible), clear; each with how many there are, how many have no
    detection of their class matched (IoU >= 0.5), and how many are matched with ADD-S beyond 10 %
    of the diameter. What `teachcell eval` says a next step should aim at."""
    out = {k: {"n": 0, "undetected": 0, "pose": 0} for k in ("cut", "occluded", "clear")}
    for r in rows_edges:
        if r["gt_cls"] < 0:
            continue
        kind = "cut" if r["cut"] else "occluded" if r["visible"] < OCCLUDED_BELOW else "clear"
        out[kind]["n"] += 1
        if r["pred_cls"] != r["gt_cls"]:
            out[kind]["undetected"] += 1
        elif r["adi_edges"] >= 0.1 * classes.diameters[r["gt_cls"]]:
            out[kind]["pose"] += 1
    return out


def _summary(per_class: dict, key: str) -> dict:
    """The thesis's table row: AP, AD-S, ADD-S (and ADD where defined) per class, for raw or prior."""
    rows = {}
    for name, m in per_class.items():
        rows[name] = {
            "ap": m["ap"],
            "ads_mm": m[f"ads_mm_{key}"],
            "adds_correct": m[f"adds_correct_{key}"],
            "add_correct": m.get(f"add_correct_{key}"),
            "n": m["n"],
        }
    valid = [r for r in rows.values() if r["n"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a class never detected has no AD-S: nan, skipped
        avg = {
            k: float(np.nanmean([r[k] for r in valid])) if valid else float("nan")
            for k in ("ap", "ads_mm", "adds_correct")
        }
    return {"per_class": rows, "average": avg}


def evaluate(
    data: Path,
    checkpoint: Path,
    out: Path,
    split: str = "test",
    limit: int | None = None,
    overlays: int = 8,
    predictor: Predictor | None = None,
) -> dict:
    """Score a checkpoint on a BOP split of `data` (see the module doc)."""
    predictor = predictor or Predictor(checkpoint)
    frames = read_split(data, split, predictor.classes)
    if limit:
        frames = frames[:limit]

    def images():
        for f in frames:
            rgb = cv2.cvtColor(cv2.imread(str(f.rgb_path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
            yield Scored(rgb, f.K, f.T_cam_table, f.instances, f.scene, f.im, f.roi_box)

    metrics = evaluate_images(predictor, images(), Path(out), overlays, split, total=len(frames))
    metrics.update({"data": str(data), "split": split, "checkpoint": str(checkpoint)})
    bop.atomic_write_json(Path(out) / "metrics.json", _clean(metrics))
    return metrics


@dataclass
class Scored:
    """One image to score: what the network is given, and the truth (camera-frame instances)."""

    rgb: np.ndarray
    K: np.ndarray
    T_cam_table: np.ndarray | None
    instances: list
    scene: int
    im: int
    roi_box: tuple | None = None  # the setup's region (`data.region_box`); None: the network's own


def evaluate_images(
    predictor: Predictor,
    images: Iterable[Scored],
    out: Path,
    overlays: int = 8,
    tag: str = "test",
    total: int | None = None,
) -> dict:
    """Score any stream of images with their truth (a BOP split, or full cell renders)."""
    classes = predictor.classes
    names = list(classes.names)
    points = classes.points(POINTS, seed=1).astype(float)
    symmetries = class_symmetries(classes)
    sizes = model_sizes(names)
    out = Path(out)
    (out / "overlays").mkdir(parents=True, exist_ok=True)
    rows, rows_edges, csv, times = [], [], ["scene_id,im_id,obj_id,score,R,t,time"], []
    n_images = 0
    for n_img, f in enumerate(tqdm(images, desc=f"eval {tag}", total=total, mininterval=2.0)):
        n_images += 1
        scored = score_image(predictor, f, points, symmetries)
        rows.extend(scored["rows"])
        rows_edges.extend(scored["rows_edges"])
        csv.extend(scored["csv"])
        times.append(scored["network_s"])
        if n_img < overlays:
            truth = [(names[g.cls], _T(g.R, g.t)) for g in f.instances]
            shown = [  # what the robot would act on: above the preset's own threshold, acting poses and labels
                PoseDetection(label, d.score, d.box, T[:3, :3], T[:3, 3])
                for d, label, T in zip(scored["detections"], scored["acted"], scored["acting"], strict=True)
                if d.score >= predictor.preset.score_threshold and label is not None
            ]
            img = draw_detections(f.rgb, f.K, shown, sizes, truth=truth)
            cv2.imwrite(
                str(out / "overlays" / f"{tag}_{f.scene:06d}_{f.im:06d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
            )
    summaries = variant_summaries(rows, rows_edges, classes)
    acting = predictor.preset.score_threshold
    # a prediction the robot would act on (score above the preset's threshold) that matches no labelled
    # part: on images with unlabelled objects, a look-alike mistaken for one of ours
    mistaken = [names[r["pred_cls"]] for r in rows if r["gt_cls"] == -1 and r["score"] >= acting]
    # the same after the acting path (prior, edges, rests, faces): what the plugin would hand the robot,
    # less the readings the face rule finds no part under
    acted_on = [names[r["pred_cls"]] for r in rows_edges if r["gt_cls"] == -1 and r["score"] >= acting]
    per_image = lambda xs: {n: xs.count(n) / max(1, n_images) for n in names if n in xs}  # noqa: E731
    metrics = {
        "images": n_images,
        "false_positives_per_image": len(mistaken) / max(1, n_images),
        # what each false positive was taken for: on look-alikes, which part an unknown object passes as
        "false_positives_per_image_as": per_image(mistaken),
        "false_positives_per_image_acting": len(acted_on) / max(1, n_images),
        "false_positives_per_image_acting_as": per_image(acted_on),
        "false_positives_at_score": acting,
        "preset": predictor.preset.name,
        **summaries,
        "acting_misses": acting_misses(rows_edges, classes),
        "network_ms_mean": float(np.mean(times) * 1000) if times else float("nan"),
    }
    metrics["per_class"] = metrics["prior"]["per_class"]
    metrics["average"] = metrics["prior"]["average"]
    bop.atomic_write_bytes(out / "results.csv", ("\n".join(csv) + "\n").encode())
    return _clean(metrics)


# AP needs the whole ranking, so evaluation keeps low-scoring detections (the plugin's own threshold,
# the preset's score_threshold, decides what the robot acts on)
EVAL_SCORE_THRESHOLD = 0.05


def score_image(
    predictor: Predictor,
    f: Scored,
    points: np.ndarray,
    symmetries: tuple,
    score_threshold: float = EVAL_SCORE_THRESHOLD,
) -> dict:
    """One image: predictions (raw, with the support prior, with prior and edges) matched to its truth
    -> metric rows. `points` and `symmetries`: each class's model points and its BOP symmetry
    entries (`class_symmetries`), which ADD-S turns the estimate by. `rows` carry the network's labels
    (raw and prior poses); `rows_edges` the labels the plugin acts on (a board's length as its edges
    read it; `read_faces`: a look-alike whose aligned pose hides its face is unknown_button)."""
    classes = predictor.classes
    csv = []
    t0 = time.perf_counter()
    dets, timing = predictor.predict(f.rgb, f.K, f.T_cam_table, score_threshold, f.roi_box)
    labels = [d.label for d in dets]
    acted = labels
    if f.T_cam_table is not None:
        prior = [f.T_cam_table @ T for T in table_poses(predictor, dets, f.T_cam_table)[1]]
        aligner = EdgeAligner(f.rgb, f.K, f.T_cam_table)
        # one of each object, as the generator places them and as the cell's inventory says
        acted, in_table = table_poses(predictor, dets, f.T_cam_table, aligner=aligner, inventory=classes.names)
        scores = [d.score for d in dets]
        acted, in_table = read_faces(acted, in_table, f.T_cam_table, image=f.rgb, K=f.K, scores=scores)
        edges = [f.T_cam_table @ T for T in in_table]
    else:
        prior = edges = [d.T for d in dets]
    elapsed = time.perf_counter() - t0
    gt_boxes = _true_boxes(predictor, f)
    rows = _match(
        predictor, f, gt_boxes, dets, labels, {"raw": [d.T for d in dets], "prior": prior}, points, symmetries
    )
    # the acting column's boxes are its poses' (projected hulls): what the plugin believes, where the
    # network's box of two buttons side by side can straddle both
    acting_boxes = [
        hull_box(lb, T, f.K) if T is not None and lb is not None else d.box
        for d, lb, T in zip(dets, acted, edges, strict=True)
    ]
    rows_edges = _match(predictor, f, gt_boxes, dets, acted, {"edges": edges}, points, symmetries, acting_boxes)
    for d, T in zip(dets, prior, strict=True):
        csv.append(
            f"{f.scene},{f.im},{classes.obj_ids[classes.names.index(d.label)]},{d.score:.4f},"
            f"{' '.join(f'{v:.6f}' for v in T[:3, :3].ravel())},"
            f"{' '.join(f'{v:.3f}' for v in T[:3, 3] * 1000)},{elapsed:.4f}"
        )
    return {
        "rows": rows,
        "rows_edges": rows_edges,
        "acted": acted,
        "acting": edges,
        "csv": csv,
        "detections": dets,
        "prior": prior,
        "network_s": timing["network_s"],
    }


def class_symmetries(classes) -> tuple[dict, ...]:
    """Each class's BOP symmetry entries, as its model was written to the dataset's models_info.json."""
    return tuple(bop.symmetries(name) for name in classes.names)


def _true_boxes(predictor: Predictor, f: Scored) -> np.ndarray:
    """The full box of each true pose, (instances, 4): as the network was trained."""
    names = list(predictor.classes.names)
    return np.asarray([hull_box(names[g.cls], _T(g.R, g.t), f.K) for g in f.instances]).reshape(-1, 4)


def _match(
    predictor: Predictor,
    f: Scored,
    gt_boxes: np.ndarray,
    dets: list,
    labels: list[str],
    poses: dict,
    points,
    symmetries: tuple,
    boxes: list | None = None,
) -> list:
    """Greedy matching by score (IoU >= 0.5 with the true full box, same class) -> one row per true
    instance (its match's score and pose errors under each key of `poses`) and per unmatched prediction.
    `boxes`: the predictions' boxes, where not the network's."""
    names = list(predictor.classes.names)
    rows = []
    gts = list(f.instances)
    taken = np.zeros(len(gts), bool)
    order = np.argsort([-d.score for d in dets], kind="stable")
    boxes = [d.box for d in dets] if boxes is None else boxes
    ious = iou(np.array(boxes, float).reshape(-1, 4), gt_boxes) if dets and gts else None
    cut = [cut_by_image(b, f.rgb.shape[:2]) for b in gt_boxes]
    gt_rows = [
        {"gt_cls": g.cls, "pred_cls": -1, "score": 0.0, "ignored": g.visible < MIN_VISIBLE}
        | {"visible": g.visible, "cut": c}
        for g, c in zip(gts, cut, strict=True)
    ]
    for i in order:
        d = dets[i]
        if labels[i] is None:  # not a part (`read_faces`): nothing acts on it, so it neither matches nor misleads
            continue
        c = names.index(labels[i])
        j = -1
        if ious is not None:
            cand = np.where(~taken & (np.array([g.cls for g in gts]) == c), ious[i], -1.0)
            j = int(np.argmax(cand)) if cand.max() >= 0.5 else -1
        if j >= 0:
            taken[j] = True
            g = gts[j]
            r = gt_rows[j]
            r.update(pred_cls=c, score=d.score)
            for key, Ts in poses.items():
                T = Ts[i]
                r[f"adi_{key}"] = adi(points[c], T[:3, :3], T[:3, 3], g.R, g.t, symmetries[c])
                r[f"add_{key}"] = add(points[c], T[:3, :3], T[:3, 3], g.R, g.t)
        else:
            rows.append({"gt_cls": -1, "pred_cls": c, "score": d.score, "ignored": False})
    rows.extend(r for r in gt_rows if not r["ignored"] or r["pred_cls"] >= 0)
    return rows


def _T(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, np.floating | np.integer):
        return _clean(x.item())
    return x


def tilt_calibration(
    predictor: Predictor, data: str | Path | list, split: str = "val", limit: int | None = 200
) -> dict:
    """Per resting pose (by the true tilt's nearest catalogue pose): mean and spread (degrees) of the tilt
    the network predicts, from the detections matched within 3 cm on `split`. The support prior's MAP
    choice of resting pose uses it, so a network whose tilt says little falls back on the catalogue's
    resting probabilities instead of laying upright parts down."""
    from perception.posenet.resting import _spec, _tilt

    roots = dataset_roots(data)  # several sets trained together: an even share of each
    share = None if limit is None else max(1, limit // len(roots))
    frames = [f for r in roots for f in read_split(r, split, predictor.classes)[:share]]
    seen: dict[str, list[float]] = {}
    for f in tqdm(frames, desc="tilt calibration", mininterval=2.0):
        rgb = cv2.cvtColor(cv2.imread(str(f.rgb_path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        dets, _ = predictor.predict(rgb, f.K, f.T_cam_table, roi_box=f.roi_box)
        T_table_cam = np.linalg.inv(f.T_cam_table)
        for inst in f.instances:
            name = predictor.classes.names[inst.cls]
            spec = _spec(name)
            cands = [d for d in dets if d.label == name and np.linalg.norm(d.t - inst.t) < 0.03]
            if spec is None or len(spec.resting_poses) < 2 or not cands:
                continue
            true_tilt = _tilt((T_table_cam @ _T(inst.R, inst.t))[:3, :3])
            rest = min(spec.resting_poses, key=lambda r: abs(_tilt(r.pose[:3, :3]) - true_tilt))
            d = min(cands, key=lambda d: np.linalg.norm(d.t - inst.t))
            seen.setdefault(rest.name, []).append(float(np.degrees(_tilt((T_table_cam @ d.T)[:3, :3]))))
    return {k: (float(np.mean(v)), max(5.0, float(np.std(v)))) for k, v in seen.items() if len(v) >= 10}
