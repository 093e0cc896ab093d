"""From a camera image to 6D detections: warp, network, decode, NMS, poses in the camera frame.

A `Predictor` holds a trained network with the class list and region of interest it was trained
with; `predict(image, K, T_cam_table)` returns detections whose poses are in the camera's own frame
(the warp's augmentation is identity at inference, so only K changes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from perception.posenet.anchors import decode
from perception.posenet.checkpoint import load_shipped
from perception.posenet.data import ClassInfo, to_tensor_layout
from perception.posenet.engine import engine as make_engine
from perception.posenet.geometry import Warp, frame_warp, roi_warp
from perception.posenet.loss import lift_translation, rotvec_to_matrix
from perception.posenet.model import PoseNet
from perception.posenet.presets import Preset

NMS_IOU = 0.5
PRE_NMS = 300


@dataclass
class PoseDetection:
    label: str
    score: float
    box: np.ndarray  # x0, y0, x1, y1 in the camera image's pixels
    R: np.ndarray  # camera frame
    t: np.ndarray  # m, camera frame

    @property
    def T(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R, self.t
        return T


def decode_outputs(out: dict, anchors, strides, K: torch.Tensor, score_threshold: float, max_detections: int):
    """One image's raw outputs -> (labels, scores, boxes, R, t) after class-agnostic NMS.

    Class-agnostic because one body is one object: a red button must not also come out as
    `unknown_button` at the same place."""
    from torchvision.ops import nms

    scores_all = torch.sigmoid(out["cls"])  # (N, C)
    scores, labels = scores_all.max(1)
    keep = (scores >= score_threshold).nonzero()[:, 0]
    if len(keep) > PRE_NMS:
        keep = keep[scores[keep].topk(PRE_NMS).indices]
    boxes = decode(anchors[keep], out["box"][keep])
    k2 = nms(boxes, scores[keep], NMS_IOU)[:max_detections]
    idx = keep[k2]
    R = rotvec_to_matrix(out["rot"][idx] * torch.pi)
    t = lift_translation(out["trans"][idx], anchors[idx], strides[idx], K)
    return labels[idx], scores[idx], boxes[k2], R, t


class Predictor:
    def __init__(self, checkpoint: str | Path, engine: str = "auto"):
        path = Path(checkpoint)
        weights, cfg = load_shipped(path)
        self.preset = Preset.from_dict(cfg["preset"])
        self.classes = ClassInfo.from_dict(cfg["classes"])
        self.roi_box = tuple(tuple(v) for v in cfg["roi_box"]) if cfg.get("roi_box") else None
        self.model = PoseNet(self.preset, len(self.classes.names), load_pretrained=False)
        self.model.load_state_dict(weights)
        self.model.eval()
        self.config = cfg
        self.engine = make_engine(engine, self.model, self.preset.input_hw, path)

    def warp(self, image_hw, K: np.ndarray, T_cam_table: np.ndarray | None, roi_box: tuple | None = None) -> Warp:
        """`roi_box`: the setup's region (`data.region_box`); by default the one the network was
        trained on, which is right only where parts lie where they lay in its training images."""
        if self.preset.roi:
            if T_cam_table is None:
                raise ValueError(
                    "this posenet crops the table's region: it needs the camera-to-table transform (marker)"
                )
            return roi_warp(K, T_cam_table, roi_box or self.roi_box, self.preset.input_hw, image_hw=image_hw)
        return frame_warp(K, image_hw, self.preset.input_hw)

    @torch.inference_mode()
    def predict(
        self,
        image_rgb: np.ndarray,
        K: np.ndarray,
        T_cam_table: np.ndarray | None = None,
        score_threshold: float | None = None,
        roi_box: tuple | None = None,
    ) -> tuple[list[PoseDetection], dict]:
        t0 = time.perf_counter()
        warp = self.warp(image_rgb.shape[:2], K, T_cam_table, roi_box)
        x = to_tensor_layout(warp.image(image_rgb, self.preset.input_hw))[None]
        K2 = torch.from_numpy(warp.K(K)).float()
        t1 = time.perf_counter()
        out = self.engine(x)
        t2 = time.perf_counter()
        thr = self.preset.score_threshold if score_threshold is None else score_threshold
        labels, scores, boxes, R, t = decode_outputs(
            out, self.model.anchors, self.model.strides, K2, thr, self.preset.max_detections
        )
        back = np.linalg.inv(warp.matrix)
        dets = []
        for i in range(len(labels)):
            b = boxes[i].numpy().astype(float)
            corners = np.array([[b[0], b[1], 1], [b[2], b[3], 1]]) @ back.T
            dets.append(
                PoseDetection(
                    self.classes.names[int(labels[i])],
                    float(scores[i]),
                    np.r_[corners[0, :2], corners[1, :2]],
                    R[i].numpy().astype(float),
                    t[i].numpy().astype(float),
                )
            )
        t3 = time.perf_counter()
        return dets, {
            "prepare_s": t1 - t0,
            "network_s": t2 - t1,
            "decode_s": t3 - t2,
            "warp": warp.matrix.tolist(),
            "engine": self.engine.name,
        }


def draw_detections(
    image_rgb: np.ndarray,
    K: np.ndarray,
    dets: list[PoseDetection],
    sizes: dict[str, np.ndarray],
    colour=(255, 64, 64),
    truth: list[tuple[str, np.ndarray]] | None = None,
) -> np.ndarray:
    """Overlay 3D boxes: predictions in `colour`, ground truth (name, 4x4 camera pose) in green."""
    from perception.overlay import box_corners, draw_box
    from perception.posenet.geometry import project

    img = image_rgb.copy()

    def box3d(name, T, col, text):
        if T[2, 3] <= 0.01:
            return
        px = project(K, T, box_corners(*sizes[name])).round().astype(int)
        draw_box(img, px, col)
        if text:
            cv2.putText(img, text, tuple(px.min(0)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, col, 1, cv2.LINE_AA)

    for name, T in truth or []:
        box3d(name, T, (64, 220, 64), "")
    for d in dets:
        box3d(d.label, d.T, colour, f"{d.label} {d.score:.2f}")
    return img


def model_sizes(names) -> dict[str, np.ndarray]:
    from perception import bop

    return {n: np.asarray(bop.model_mesh(n).bounds) for n in names}
