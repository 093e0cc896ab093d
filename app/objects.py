"""`teachcell objects add|list`: the user catalogue, with a preview of each object's resting poses.

The geometry (units, frame, stable poses, BOP id) is decided in domains/user_objects.py; here the
object is also written as a BOP model (`models/obj_XXXXXX.ply` and its `models_info.json` entry with
diameter and symmetries) and drawn in each resting pose with its probability (`preview.png`), so a
person sees at once whether the unit and the poses make sense before generating data with it.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from domains import pose as P
from domains.user_objects import MeshSpec, catalogue_dir
from perception import bop
from perception.camera import Intrinsics, look_at
from perception.render import Light, ObjectRenderer

TILE = Intrinsics(320, 240, 400.0, 400.0, 160.0, 120.0)
LIGHT = Light((0.3, -0.6, -0.75), (1.0, 1.0, 1.0), 0.55, 0.6, 0.2)


def write_model(spec: MeshSpec) -> dict:
    """The object's BOP model and models_info entry, beside its record."""
    return bop.write_models(Path(spec.mesh_file).parent / "models", [spec.name])


def preview(spec: MeshSpec) -> Path:
    """Each resting pose on a grey floor line, seen from 45 degrees above, with its probability."""
    renderer = ObjectRenderer([spec.name])
    try:
        size = float(np.max(spec.mesh().extents))
        distance = size * TILE.fx / (0.45 * TILE.width)
        tiles = []
        for rest in spec.resting_poses:
            middle = np.array([0.0, 0.0, rest.pose[2, 3]])  # half the resting height: the view's centre
            eye = middle + distance * np.array([0.0, -np.cos(np.pi / 4), np.sin(np.pi / 4)])
            pose = np.linalg.inv(look_at(eye, middle)) @ P.make(rotation=P.rot_z(0.5)) @ rest.pose
            rgb, seg = renderer.render({spec.name: pose}, TILE, LIGHT)
            tile = np.where((seg >= 0)[..., None], rgb, np.uint8(235))
            cv2.putText(tile, rest.name, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30), 1, cv2.LINE_AA)
            cv2.putText(tile, f"p = {rest.probability:.2f}", (6, 36), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30), 1)
            tiles.append(tile)
    finally:
        renderer.close()
    path = Path(spec.mesh_file).parent / "preview.png"
    bop.atomic_write_png(path, cv2.cvtColor(np.hstack(tiles), cv2.COLOR_RGB2BGR))
    return path


def describe(spec: MeshSpec) -> str:
    rests = ", ".join(f"{r.name} p={r.probability:.2f}" for r in spec.resting_poses)
    return f"{spec.name} (BOP id {spec.obj_id}, {spec.mass * 1000:.1f} g, symmetry {spec.symmetry}): {rests}"


__all__ = ["catalogue_dir", "describe", "preview", "write_model"]
