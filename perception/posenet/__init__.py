"""posenet: an EfficientPose-style 6D pose network (effdet's EfficientDet + BiFPN, timm backbones).

Needs the `posenet` extra (torch, timm, effdet). Modules: `presets` (sizes), `model` (the network),
`anchors` (anchor boxes and matching), `geometry` (what the network sees: crop, resize, 6DoF
augmentation), `data` (BOP reading), `loss`, `train`, `predict`, `evaluate`, `plugin`.
"""
