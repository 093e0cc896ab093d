"""EfficientPose's loss: focal classification + smooth-L1 box + 0.02 x the transformation loss.

The transformation loss is the mean distance (mm) between the model points under the predicted and
the true pose, for every positive anchor: ADD for asymmetric objects, the nearest-point ADD-S for
symmetric ones (a board turned by 180 degrees, a plain button turned about its axis), so a network
is never pushed towards a yaw it cannot see.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from perception.posenet.anchors import encode, match

ALPHA, GAMMA = 0.25, 1.5
TRANSFORMATION_WEIGHT = 0.02
# z = exp(raw) * f / DEPTH_PER_FOCAL: a 40 mm button 20 px wide in the input is at f / 500; starting
# near that keeps the first transformation losses about the rotation, not a metre of depth
DEPTH_PER_FOCAL = 600.0


def rotvec_to_matrix(v: torch.Tensor) -> torch.Tensor:
    """Rodrigues for (N, 3) axis-angle vectors -> (N, 3, 3), smooth at zero."""
    theta = v.norm(dim=-1, keepdim=True).clamp(min=1e-8)
    k = v / theta
    K = torch.zeros(v.shape[0], 3, 3, dtype=v.dtype, device=v.device)
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = torch.sin(theta)[..., None], torch.cos(theta)[..., None]
    eye = torch.eye(3, dtype=v.dtype, device=v.device).expand_as(K)
    return eye + s * K + (1 - c) * (K @ K)


def lift_translation(raw: torch.Tensor, anchors: torch.Tensor, strides: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """(N, 3) [dx, dy, log(z/f)] per anchor -> (N, 3) camera-frame translation in m, with K (3, 3)."""
    acx, acy = (anchors[:, 0] + anchors[:, 2]) / 2, (anchors[:, 1] + anchors[:, 3]) / 2
    u, v = acx + raw[:, 0] * strides, acy + raw[:, 1] * strides
    z = torch.exp(raw[:, 2].clamp(-6, 6)) * K[0, 0] / DEPTH_PER_FOCAL
    x = (u - K[0, 2]) * z / K[0, 0]
    y = (v - K[1, 2]) * z / K[1, 1]
    return torch.stack([x, y, z], -1)


def pose_outputs(out: dict, b: int, idx: torch.Tensor, anchors, strides, K) -> tuple[torch.Tensor, torch.Tensor]:
    R = rotvec_to_matrix(out["rot"][b, idx] * torch.pi)
    t = lift_translation(out["trans"][b, idx], anchors[idx], strides[idx], K)
    return R, t


def point_distance(points: torch.Tensor, R_p, t_p, R_g, t_g, symmetric: torch.Tensor) -> torch.Tensor:
    """(P,) mean point distances (same unit as points/t); nearest-point where `symmetric`."""
    pred = points @ R_p.transpose(1, 2) + t_p[:, None]
    true = points @ R_g.transpose(1, 2) + t_g[:, None]
    add = (pred - true).norm(dim=-1).mean(-1)
    if not symmetric.any():
        return add
    out = add.clone()
    out[symmetric] = torch.cdist(true[symmetric], pred[symmetric]).min(-1).values.mean(-1)
    return out


def posenet_loss(out: dict, batch: dict, anchors, strides, points: torch.Tensor, symmetric: torch.Tensor) -> dict:
    """points: (C, M, 3) in m; symmetric: (C,) bool. Returns the total and its parts (floats for logs)."""
    B, N, C = out["cls"].shape
    cls_target = torch.zeros(B, N, C)
    valid = torch.ones(B, N, dtype=torch.bool)
    box_losses, tf_losses, n_pos = [], [], 0
    for b in range(B):
        g = batch["cls"][b] >= 0
        gcls, gbox = batch["cls"][b][g], batch["boxes"][b][g]
        m = match(anchors, gbox, batch["ignore"][b])
        valid[b] = m != -2
        pos = (m >= 0).nonzero()[:, 0]
        if len(pos) == 0:
            continue
        j = m[pos]
        n_pos += len(pos)
        cls_target[b, pos, gcls[j]] = 1.0
        box_losses.append(
            F.smooth_l1_loss(out["box"][b, pos], encode(anchors[pos], gbox[j]), beta=0.11, reduction="sum")
        )
        R_p, t_p = pose_outputs(out, b, pos, anchors, strides, batch["K"][b])
        c = gcls[j]
        d = point_distance(
            points[c] * 1000.0, R_p, t_p * 1000.0, batch["R"][b][g][j], batch["t"][b][g][j] * 1000.0, symmetric[c]
        )
        tf_losses.append(d.sum())
    norm = max(1, n_pos)
    logits = out["cls"]
    p = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, cls_target, reduction="none")
    p_t = p * cls_target + (1 - p) * (1 - cls_target)
    a_t = ALPHA * cls_target + (1 - ALPHA) * (1 - cls_target)
    focal = (a_t * (1 - p_t) ** GAMMA * ce)[valid].sum() / norm
    box = torch.stack(box_losses).sum() / norm if box_losses else logits.sum() * 0
    tf = torch.stack(tf_losses).sum() / norm if tf_losses else logits.sum() * 0
    total = focal + box + TRANSFORMATION_WEIGHT * tf
    return {"loss": total, "focal": focal.item(), "box": box.item(), "transformation_mm": tf.item(), "positives": n_pos}
