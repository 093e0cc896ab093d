"""Pose and detection metrics as the thesis and the BOP toolkit define them (numpy; no torch).

ADD is the mean distance between corresponding model points under the two poses; ADD-S (BOP's ADI)
pairs each point under the true pose with the nearest point under the estimate, so an object turned
by one of its symmetries scores zero. A pose is correct below 10 % of the model's diameter. AP is
the area under the all-points interpolated precision-recall curve of 2D boxes at IoU >= 0.5.

Model points drawn at random on a surface do not map onto each other under the part's symmetry, so
ADD-S among them alone read a perfect estimate turned by it as 2.3 mm off (board2), 2.9 mm (board3)
and 0.9-1.2 mm (a button turned about its axis; 1000 points each). `adi` takes the part's symmetries
and scores the estimate turned by each of them too, the least counting: every figure in mm before
session 41 carries that floor wherever a symmetric part's estimate was turned.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

CORRECT_FRACTION = 0.1  # of the diameter
IOU_MATCH = 0.5


def _posed(points: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    return points @ np.asarray(R).T + np.asarray(t).reshape(1, 3)


def add(points: np.ndarray, R_est, t_est, R_gt, t_gt) -> float:
    """Mean distance between corresponding model points (units of `points` and `t`)."""
    return float(np.linalg.norm(_posed(points, R_est, t_est) - _posed(points, R_gt, t_gt), axis=1).mean())


def adi(points: np.ndarray, R_est, t_est, R_gt, t_gt, symmetries: dict | None = None) -> float:
    """ADD-S: for each truly posed point, the distance to the nearest estimated one, averaged (KD-tree).
    `symmetries`: the part's BOP symmetry entries (`perception.bop.symmetries`, translations in mm).
    The estimate is then also scored turned by each discrete one, and by the turn about a continuous
    one's axis that lays its points best onto the truth's: all describe the same estimated surface,
    and the least is what the sampled points would read if they were the whole surface."""
    truth = _posed(points, R_gt, t_gt)
    R_est, t_est = np.asarray(R_est, float), np.asarray(t_est, float).reshape(3)
    symmetries = symmetries or {}
    candidates = [(R_est, t_est)]
    for flat in symmetries.get("symmetries_discrete", []):
        S = np.asarray(flat, float).reshape(4, 4)
        candidates.append((R_est @ S[:3, :3], R_est @ (S[:3, 3] / 1000.0) + t_est))
    for axis in symmetries.get("symmetries_continuous", []):
        candidates += [_best_turn(points, R, t, truth, axis) for R, t in list(candidates)]
    best = np.inf
    for R, t in candidates:
        d, _ = cKDTree(_posed(points, R, t)).query(truth, k=1)
        best = min(best, float(d.mean()))
    return best


def _best_turn(points: np.ndarray, R: np.ndarray, t: np.ndarray, truth: np.ndarray, axis: dict):
    """The estimate (R, t) turned about a continuous symmetry's axis (model frame; offset in mm) by the
    angle that brings its points nearest, in the least-squares sense, to `truth` (the same points truly
    posed): the angle is closed-form, from the points' parts across and around the axis."""
    a = np.asarray(axis["axis"], float)
    a /= np.linalg.norm(a)
    o = np.asarray(axis["offset"], float) / 1000.0
    p = points - o
    y = (truth - t) @ R - o  # where each point should lie, in the estimate's frame about the offset
    across = p - np.outer(p @ a, a)
    around = np.cross(a, p)
    theta = np.arctan2(float((y * around).sum()), float((y * across).sum()))
    c, s = np.cos(theta), np.sin(theta)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    turn = np.eye(3) + s * K + (1.0 - c) * K @ K
    return R @ turn, R @ (o - turn @ o) + t


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU between (N, 4) and (M, 4) boxes as x0, y0, x1, y1 -> (N, M)."""
    a, b = np.atleast_2d(a).astype(float), np.atleast_2d(b).astype(float)
    lo = np.maximum(a[:, None, :2], b[None, :, :2])
    hi = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(hi - lo, 0, None).prod(axis=2)
    area = lambda x: np.clip(x[:, 2] - x[:, 0], 0, None) * np.clip(x[:, 3] - x[:, 1], 0, None)  # noqa: E731
    union = area(a)[:, None] + area(b)[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def average_precision(scores: list[float], true_positive: list[bool], n_truth: int) -> float:
    """All-points interpolated AP of one class (VOC 2010+ / COCO-style envelope)."""
    if n_truth == 0:
        return float("nan")
    if not scores:
        return 0.0
    order = np.argsort(-np.asarray(scores), kind="stable")
    tp = np.asarray(true_positive, float)[order]
    fp = 1.0 - tp
    recall = np.cumsum(tp) / n_truth
    precision = np.cumsum(tp) / np.maximum(np.cumsum(tp) + np.cumsum(fp), 1e-12)
    r = np.concatenate([[0.0], recall, [1.0]])
    p = np.concatenate([[1.0], precision, [0.0]])
    p = np.maximum.accumulate(p[::-1])[::-1]
    return float(np.sum((r[1:] - r[:-1]) * p[1:]))


def match_detections(pred_boxes: np.ndarray, pred_scores: np.ndarray, gt_boxes: np.ndarray) -> list[int]:
    """Greedy matching by score (one class): for each prediction the ground-truth index it takes, or -1."""
    taken = np.zeros(len(gt_boxes), bool)
    out = [-1] * len(pred_boxes)
    if len(gt_boxes) == 0 or len(pred_boxes) == 0:
        return out
    ious = iou(pred_boxes, gt_boxes)
    for i in np.argsort(-np.asarray(pred_scores), kind="stable"):
        cand = np.where(~taken, ious[i], -1.0)
        j = int(np.argmax(cand))
        if cand[j] >= IOU_MATCH:
            taken[j] = True
            out[i] = j
    return out
