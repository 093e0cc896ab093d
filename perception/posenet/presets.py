"""Network presets: the thesis's phi = 0 and a lean CPU preset, plus a tiny one for tests.

`lite` is designed for the cell's fixed camera on two CPU cores: instead of shrinking the whole
1280 x 720 frame, it crops the table's region of interest (the placement box, projected through the
camera-to-table transform the marker gives) and resizes that to 384 x 256. In this cell the workspace
fills most of the view, so the crop gains only 1.3x (a 22 mm button is about 10 px instead of 8); on a
photo where the table is a small part of the frame it gains more. EfficientNet-Lite0 (ReLU6, no
squeeze-excite: fast on a CPU) with a two-cell BiFPN and anchors at scale 2 for small parts.
`lite_frame` is `lite` on the whole frame, letterboxed: for data without a table to crop to (the
domain-randomised screws, free in 6D) and for comparing datasets of both kinds under one network.
`phi0` keeps EfficientPose's phi = 0 sizes (EfficientNet-B0, BiFPN 64
wide, 3 cells, 3-deep sub-nets, 512 px wide) on the whole frame, letterboxed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Preset:
    name: str
    effdet: str  # effdet config the backbone, BiFPN and class/box heads come from
    input_hw: tuple[int, int]  # network input (height, width); both divisible by 128 (BiFPN levels 3-7)
    roi: bool  # crop to the table's region of interest (else: the whole frame, letterboxed)
    fpn_channels: int | None = None  # None: the effdet config's
    fpn_repeats: int | None = None
    head_repeats: int | None = None  # class/box sub-net depth
    anchor_scale: float | None = None  # None: the effdet config's (Lite0 3, D0 4); smaller for small parts
    pose_depth: int = 3  # rotation/translation sub-net depth
    refine_steps: int = 1  # iterative refinement of rotation and translation
    pretrained: bool = True  # seed Lite0 from the ImageNet weights in the efficientnet-lite0 wheel
    model_points: int = 500  # points of the transformation loss
    score_threshold: float = 0.3
    max_detections: int = 30

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Preset:
        d = dict(d)
        d["input_hw"] = tuple(d["input_hw"])
        return cls(**d)


PRESETS = {
    "phi0": Preset("phi0", "tf_efficientdet_d0", (384, 512), roi=False, pretrained=False),
    "lite": Preset(
        "lite", "tf_efficientdet_lite0", (256, 384), roi=True, fpn_repeats=2, anchor_scale=2.0, pose_depth=2
    ),
    "lite_frame": Preset(
        "lite_frame", "tf_efficientdet_lite0", (256, 384), roi=False, fpn_repeats=2, anchor_scale=2.0, pose_depth=2
    ),
    "tiny": Preset(
        "tiny",
        "tf_efficientdet_lite0",
        (128, 128),
        roi=True,
        fpn_channels=16,
        fpn_repeats=1,
        head_repeats=1,
        anchor_scale=2.0,
        pose_depth=1,
        pretrained=False,
        model_points=100,
    ),
}


def preset(name: str) -> Preset:
    if name not in PRESETS:
        raise ValueError(f"unknown posenet preset {name!r}; available: {', '.join(PRESETS)}")
    return PRESETS[name]
