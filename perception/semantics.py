"""The semantics study: how well the scene manager reads "which button is in which slot" from poses.

On images with semantic ground truth (a dataset's `scene_semantic_gt.json`), every button-slot
distance is computed once per image and metric (centre-to-centre, or AD-S: the mean distance from
the model points at the seated pose to the nearest model point at the detected pose, looked up for
all slots in one compiled pass in a distance table over the button's axis half-plane: see
`perception.scene.ads_distances`), then the double-check assignment is swept over
thresholds. Boards are symmetric, so a board's predicted slot names and their reversed twin are both
compared with the truth and the one with more agreements counts, as the thesis does. The result is
precision, recall and F1 per threshold, the best-F1 threshold per metric, the sweep's time per
metric, and a precision-recall plot with the best points marked (thesis Fig. 5.7 and 5.8).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from domains.buttons.catalogue import BOARDS, BUTTONS
from perception.plugin import Detection
from perception.scene import ads_distances, prepare_ads

THRESHOLDS = np.linspace(0.002, 0.080, 79)  # m: 2 to 80 mm in 1 mm steps
METRICS = ("cc", "ads")


@dataclass
class SemanticImage:
    detections: list[Detection]  # named, in one frame (the table's)
    truth: dict[str, str | None]  # slot -> button in it, or None


def pair_distances(detections: list[Detection], metric: str) -> dict[tuple[str, str], float]:
    """Every detected button to every slot of every detected board (m), vectorised per button."""
    poses = {d.name: d.pose for d in detections if d.name}
    slots = {}
    for board in (b for b in BOARDS if b in poses):
        slots.update(BOARDS[board].slot_poses(poses[board]))
    out: dict[tuple[str, str], float] = {}
    if not slots:
        return out
    names = list(slots)
    for button in (b for b in BUTTONS if b in poses):
        spec = BUTTONS[button]
        seated = np.stack([spec.seated_pose(slots[s]) for s in names])  # (S, 4, 4)
        if metric == "cc":
            d = np.linalg.norm(seated[:, :3, 3] - poses[button][:3, 3], axis=1)
        else:
            d = ads_distances(button, poses[button], seated)
        out.update({(button, s): float(v) for s, v in zip(names, d, strict=True)})
    return out


def assign(dist: dict[tuple[str, str], float], threshold: float) -> dict[str, str]:
    """slot -> button: pairs under the threshold that pick each other as nearest (the double-check)."""
    if not dist:
        return {}
    best_slot: dict[str, tuple[float, str]] = {}
    best_button: dict[str, tuple[float, str]] = {}
    for (b, s), d in dist.items():
        best_slot[b] = min(best_slot.get(b, (np.inf, "")), (d, s))
        best_button[s] = min(best_button.get(s, (np.inf, "")), (d, b))
    return {s: b for (b, s), d in dist.items() if d < threshold and best_slot[b][1] == s and best_button[s][1] == b}


def reversed_slot(slot: str) -> str:
    board, i = slot.rsplit("_slot", 1)
    return f"{board}_slot{BOARDS[board].n_slots + 1 - int(i)}"


def count(pred: dict[str, str], truth: dict[str, str | None]) -> tuple[int, int, int]:
    """TP, FP, FN of "button in slot" claims, each board read in its better orientation."""
    tp = fp = fn = 0
    for board in BOARDS:
        slots = [s for s in truth if s.startswith(board + "_")]
        best = None
        for flip in (False, True):
            p = {(reversed_slot(s) if flip else s): b for s, b in pred.items() if s.startswith(board + "_")}
            t = {(s, b) for s in slots if (b := truth[s])}
            claims = set(p.items())
            score = (len(claims & t), len(claims - t), len(t - claims))
            if best is None or score[0] > best[0] or (score[0] == best[0] and score[1] + score[2] < best[1] + best[2]):
                best = score
        tp, fp, fn = tp + best[0], fp + best[1], fn + best[2]
    return tp, fp, fn


def sweep(images: Iterable[SemanticImage], thresholds: np.ndarray = THRESHOLDS) -> dict:
    images = list(images)
    result = {"images": len(images), "thresholds_mm": (thresholds * 1000).round(3).tolist()}
    t0 = time.perf_counter()
    prepare_ads()  # once per process, like building a KD-tree: timed apart from the sweep
    result["ads_setup_s"] = time.perf_counter() - t0
    for metric in METRICS:
        t0 = time.perf_counter()
        tally = np.zeros((len(thresholds), 3), int)
        for img in images:
            dist = pair_distances(img.detections, metric)
            for k, th in enumerate(thresholds):
                tally[k] += count(assign(dist, th), img.truth)
        seconds = time.perf_counter() - t0
        tp, fp, fn = tally.T
        precision = np.where(tp + fp > 0, tp / np.maximum(tp + fp, 1), 1.0)
        recall = np.where(tp + fn > 0, tp / np.maximum(tp + fn, 1), 1.0)
        f1 = np.where(precision + recall > 0, 2 * precision * recall / np.maximum(precision + recall, 1e-12), 0.0)
        k = int(np.argmax(f1))
        result[metric] = {
            "precision": precision.tolist(),
            "recall": recall.tolist(),
            "f1": f1.tolist(),
            "best": {
                "threshold_mm": float(thresholds[k] * 1000),
                "f1": float(f1[k]),
                "precision": float(precision[k]),
                "recall": float(recall[k]),
            },
            "sweep_s": seconds,
        }
    result["ads_cc_time_ratio"] = result["ads"]["sweep_s"] / max(result["cc"]["sweep_s"], 1e-9)
    return result


def plot(result: dict, path: Path, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for metric, style in (("cc", "-"), ("ads", "--")):
        r = result[metric]
        b = r["best"]
        ax.plot(
            r["recall"],
            r["precision"],
            style,
            label=f"{metric.upper()} (best F1 {b['f1']:.3f} at {b['threshold_mm']:.0f} mm)",
        )
        ax.plot([b["recall"]], [b["precision"]], "o", color=ax.lines[-1].get_color())
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left")
    ax.set_title(title or f"button in slot, {result['images']} images")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


INVENTORY = (*BOARDS, *BUTTONS)


def semantic_truth(data: Path, frames) -> dict[Path, dict]:
    """Each scene folder's `scene_semantic_gt.json` (slot -> button per image), read once."""
    import json

    semantic: dict[Path, dict] = {}
    for scene in sorted({f.rgb_path.parent.parent for f in frames}):
        sem_file = scene / "scene_semantic_gt.json"
        if not sem_file.exists():
            raise ValueError(f"{scene}: no scene_semantic_gt.json (made by `teachcell dataset generate`)")
        semantic[scene] = json.loads(sem_file.read_text())
    return semantic


def truth_located(frame, names, noise_mm: float, rng: np.random.Generator) -> list:
    """The dataset's true poses in the table frame as (label, score, pose), optionally with seeded noise."""
    T_table_cam = np.linalg.inv(frame.T_cam_table)
    located = []
    for inst in frame.instances:
        T = np.eye(4)
        T[:3, :3] = inst.R
        T[:3, 3] = inst.t + rng.normal(0, noise_mm / 1000.0, 3) * (noise_mm > 0)
        located.append((names[inst.cls], 1.0, T_table_cam @ T))
    return located


def network_located(predictor, frame, variants=("edges",)) -> dict[str, list]:
    """The network on the frame's image, in the table frame, per pose variant: `prior` (the support
    prior) and `edges` (prior and edge alignment: what the plugin acts on). The network runs once."""
    import cv2

    from perception.posenet.resting import read_faces, table_poses
    from perception.refine import EdgeAligner

    rgb = cv2.cvtColor(cv2.imread(str(frame.rgb_path)), cv2.COLOR_BGR2RGB)
    dets, _ = predictor.predict(rgb, frame.K, frame.T_cam_table, roi_box=frame.roi_box)
    out = {}
    for v in variants:
        aligner = EdgeAligner(rgb, frame.K, frame.T_cam_table) if v == "edges" else None
        labels, poses = table_poses(predictor, dets, frame.T_cam_table, aligner=aligner)
        scores = [d.score for d in dets]
        labels, poses = read_faces(labels, poses, frame.T_cam_table, image=rgb, K=frame.K, scores=scores)
        out[v] = [(lb, d.score, T) for lb, d, T in zip(labels, dets, poses, strict=True) if lb is not None]
    return out


def from_dataset(
    data: Path,
    split: str = "test",
    perception: str = "oracle",
    checkpoint: Path | None = None,
    noise_mm: float = 0.0,
    limit: int | None = None,
    seed: int = 0,
    edges: bool = True,
) -> list[SemanticImage]:
    """Semantic images of a BOP split: detections from `oracle` (the dataset's true poses, optional
    seeded noise) or `posenet` (the network on the image with the support prior and, unless `edges` is
    off, the edge alignment: the poses the plugin acts on), all in the table frame."""
    from tqdm import tqdm

    from perception.posenet.data import class_info, read_split
    from perception.posenet.plugin import name_detections

    data = Path(data)
    if perception not in ("oracle", "posenet"):
        raise ValueError(f"semantics: unknown perception {perception!r}; valid: oracle, posenet")
    predictor = None
    if perception == "posenet":
        from perception.posenet.plugin import default_checkpoint
        from perception.posenet.predict import Predictor

        path = checkpoint or default_checkpoint()
        if path is None:
            raise ValueError("semantics with posenet needs --checkpoint (none is shipped)")
        predictor = Predictor(path)
    rng = np.random.default_rng(seed)
    classes = class_info(data)
    frames = read_split(data, split, classes)
    semantic = semantic_truth(data, frames)
    if limit:
        frames = frames[:limit]
    variant = "edges" if edges else "prior"
    out = []
    for f in tqdm(frames, desc=f"semantics ({perception})", mininterval=2.0):
        if predictor is None:
            located = truth_located(f, classes.names, noise_mm, rng)
        else:
            located = network_located(predictor, f, (variant,))[variant]
        slots = semantic[f.rgb_path.parent.parent][str(f.im)]["slots"]
        out.append(SemanticImage(name_detections(located, INVENTORY), slots))
    return out
