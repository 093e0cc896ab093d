"""Anchor boxes over the BiFPN levels, their matching to objects, and the box encoding.

Written here rather than taken from effdet's AnchorLabeler because that labeler returns only class
and box targets and drops which object each anchor matched, which the rotation and translation
targets need. Order everywhere: level, then row, column, then the anchor's (octave, aspect).
"""

from __future__ import annotations

import math

import torch

BOX_SCALE = (0.1, 0.1, 0.2, 0.2)  # encoded box targets divided by these (unit variance-ish)
POSITIVE_IOU, NEGATIVE_IOU = 0.5, 0.4


def anchor_grid(
    input_hw: tuple[int, int],
    min_level: int = 3,
    max_level: int = 7,
    num_scales: int = 3,
    aspect_ratios=((1.0, 1.0), (1.4, 0.7), (0.7, 1.4)),
    anchor_scale: float = 4.0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, 4) anchors as x0, y0, x1, y1 in input pixels, and (N,) their level's stride."""
    boxes, strides = [], []
    H, W = input_hw
    for level in range(min_level, max_level + 1):
        stride = 2**level
        h, w = math.ceil(H / stride), math.ceil(W / stride)
        ys, xs = torch.meshgrid(
            torch.arange(h) * stride + stride / 2, torch.arange(w) * stride + stride / 2, indexing="ij"
        )
        sizes = []
        for octave in range(num_scales):
            base = anchor_scale * stride * 2 ** (octave / num_scales)
            for ax, ay in aspect_ratios:
                sizes.append((base * ax / 2, base * ay / 2))
        half = torch.tensor(sizes)  # (A, 2)
        centres = torch.stack([xs, ys], -1).reshape(-1, 1, 2)  # (h*w, 1, 2)
        b = torch.cat([centres - half, centres + half], -1).reshape(-1, 4)
        boxes.append(b)
        strides.append(torch.full((b.shape[0],), float(stride)))
    return torch.cat(boxes).float(), torch.cat(strides)


def box_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    lo = torch.maximum(a[:, None, :2], b[None, :, :2])
    hi = torch.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = (hi - lo).clamp(min=0).prod(-1)
    area_a = (a[:, 2:] - a[:, :2]).clamp(min=0).prod(-1)
    area_b = (b[:, 2:] - b[:, :2]).clamp(min=0).prod(-1)
    return inter / (area_a[:, None] + area_b[None, :] - inter).clamp(min=1e-9)


def match(anchors: torch.Tensor, gt_boxes: torch.Tensor, ignored: torch.Tensor | None = None) -> torch.Tensor:
    """Per anchor: the index of its object (>= 0), -1 for background, -2 to ignore.

    IoU >= 0.5 is positive and < 0.4 background; each object also keeps its best anchor, so a small
    button below every anchor's IoU threshold still trains. `ignored`: boxes of parts in view but not
    asked for (cut too far by the image's edge); a background anchor over one (IoU >= 0.4) is ignored
    instead, so the network is not taught that the part is not there.
    """
    n = anchors.shape[0]
    out = torch.full((n,), -1, dtype=torch.long, device=anchors.device)
    if gt_boxes.shape[0]:
        ious = box_iou(anchors, gt_boxes)  # (N, G)
        best, idx = ious.max(1)
        out = torch.where(best >= POSITIVE_IOU, idx, torch.where(best < NEGATIVE_IOU, -1, -2))
        forced = ious.argmax(0)  # best anchor per object
        out[forced] = torch.arange(gt_boxes.shape[0], device=anchors.device)
    if ignored is not None and len(ignored):
        near = box_iou(anchors, ignored.to(anchors.device)).max(1).values >= NEGATIVE_IOU
        out[near & (out == -1)] = -2
    return out


def encode(anchors: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """Boxes relative to their anchors: centre offset by anchor size, log size ratio, scaled."""
    aw, ah = anchors[:, 2] - anchors[:, 0], anchors[:, 3] - anchors[:, 1]
    acx, acy = anchors[:, 0] + aw / 2, anchors[:, 1] + ah / 2
    w, h = (boxes[:, 2] - boxes[:, 0]).clamp(min=1.0), (boxes[:, 3] - boxes[:, 1]).clamp(min=1.0)
    cx, cy = boxes[:, 0] + w / 2, boxes[:, 1] + h / 2
    t = torch.stack([(cx - acx) / aw, (cy - acy) / ah, torch.log(w / aw), torch.log(h / ah)], -1)
    return t / torch.tensor(BOX_SCALE)


def decode(anchors: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
    t = codes * torch.tensor(BOX_SCALE, dtype=codes.dtype)
    aw, ah = anchors[:, 2] - anchors[:, 0], anchors[:, 3] - anchors[:, 1]
    acx, acy = anchors[:, 0] + aw / 2, anchors[:, 1] + ah / 2
    cx, cy = acx + t[:, 0] * aw, acy + t[:, 1] * ah
    w, h = aw * torch.exp(t[:, 2].clamp(max=4.0)), ah * torch.exp(t[:, 3].clamp(max=4.0))
    return torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], -1)
