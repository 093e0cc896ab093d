"""The BOP dataset format: object models, camera, and per-scene ground truth (mm, OpenCV frames).

Only the parts teachcell writes and reads are here: `models/` (PLY in mm + `models_info.json` with
diameters and symmetries), `camera.json`, and per scene `rgb/`, `mask/`, `mask_visib/`,
`scene_camera.json`, `scene_gt.json`, `scene_gt_info.json`. Every file is written atomically.
"""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np

from domains import atomic, catalogues
from domains.buttons.catalogue import BOARDS, UNKNOWN_BUTTON
from perception.camera import Intrinsics

UNKNOWN = UNKNOWN_BUTTON
# ids are unique across object sets so a dataset's labels never depend on which set made it
OBJ_IDS = {
    "board2": 1,
    "board3": 2,
    "red_button": 3,
    "arrow_button": 4,
    "safety_button": 5,
    UNKNOWN: 6,
    "m6x30_hex": 11,
    "m8x16_round": 12,
    "m8x25_socket": 13,
    "m8x50_socket": 14,
}
# the body each class's model is made from (unknown_button: the red/arrow body they share)
MODEL_OF = {**{n: n for n in OBJ_IDS if n != UNKNOWN}, UNKNOWN: "red_button"}


def obj_id(name: str) -> int:
    """BOP id of a class: the shipped table, else the id a user object was given when added."""
    if name in OBJ_IDS:
        return OBJ_IDS[name]
    return catalogues.spec(name).obj_id


def name_of_id(oid: int) -> str:
    for name, i in OBJ_IDS.items():
        if i == oid:
            return name
    from domains import user_objects

    for name, spec in user_objects.all_objects().items():
        if spec.obj_id == oid:
            return name
    raise KeyError(f"BOP object id {oid} is neither shipped nor in the user catalogue")


atomic_write_bytes = atomic.write_bytes


def atomic_write_json(path: Path, data) -> None:
    atomic.write_json(path, data, indent=1)  # BOP's files: one space an indent keeps them small


def atomic_write_png(path: Path, image: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 1])  # fast; lossless all the same
    if not ok:
        raise OSError(f"could not encode {path}")
    atomic_write_bytes(path, buf.tobytes())


def png_1bit(mask: np.ndarray) -> bytes:
    """A boolean image as a 1-bit greyscale PNG (filter 0 on every row, zlib level 1).

    Written here rather than by OpenCV because the masks are two per object per image and OpenCV's
    1-bit path cost 0.9 ms each at 1280 x 720, where packing the bits and deflating the mostly-empty
    rows takes a fraction of that; any PNG reader reads it (OpenCV as 0/255, others as 0/1)."""
    h, w = mask.shape
    rows = np.packbits(mask.astype(bool), axis=1)  # most significant bit first, as PNG packs them
    raw = np.hstack([np.zeros((h, 1), np.uint8), rows]).tobytes()

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", w, h, 1, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 1)) + chunk(b"IEND", b"")


def atomic_write_mask(path: Path, mask: np.ndarray) -> None:
    """A mask as a 1-bit PNG (reads back as 0/255 in OpenCV, 0/1 elsewhere; BOP tools test > 0)."""
    atomic_write_bytes(path, png_1bit(mask))


def atomic_write_jpg(path: Path, image: np.ndarray, quality: int = 95) -> None:
    """RGB as JPEG, as BOP's own rendered training sets store it (2 ms against 64 ms for PNG here)."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise OSError(f"could not encode {path}")
    atomic_write_bytes(path, buf.tobytes())


def model_mesh(name: str):
    return catalogues.mesh(MODEL_OF.get(name, name))


def symmetries(name: str) -> dict:
    """BOP symmetry entries (mm). Boards turn into themselves by 180 degrees about z; a plain-faced
    button about its axis by any angle. The arrow's face design breaks that, so it has none."""
    from domains.user_objects import MeshSpec, symmetry_transforms

    if isinstance(spec := catalogues.spec(MODEL_OF.get(name, name)), MeshSpec):
        return symmetry_transforms(spec)
    if name in BOARDS:
        r = np.diag([-1.0, -1.0, 1.0, 1.0])
        return {"symmetries_discrete": [r.ravel().tolist()]}
    if name == "arrow_button":
        return {}
    if getattr(catalogues.spec(MODEL_OF[name]), "head_sections", 0):
        n = catalogues.spec(name).head_sections  # a hex head turns into itself every 60 degrees
        turns = []
        for i in range(1, n):
            c, s_ = np.cos(2 * np.pi * i / n), np.sin(2 * np.pi * i / n)
            turns.append([c, -s_, 0, 0, s_, c, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
        return {"symmetries_discrete": turns}
    return {"symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]}


def write_models(folder: Path, names: list[str] | None = None) -> dict:
    info = {}
    for name in OBJ_IDS if names is None else names:
        oid = obj_id(name)
        mesh = model_mesh(name).copy()
        mesh.apply_scale(1000.0)
        ply = mesh.export(file_type="ply", encoding="ascii")
        atomic_write_bytes(folder / f"obj_{oid:06d}.ply", ply if isinstance(ply, bytes) else ply.encode())
        lo, hi = mesh.bounds
        hull = mesh.convex_hull.vertices
        diameter = float(max(np.linalg.norm(hull - v, axis=1).max() for v in hull))
        info[str(oid)] = {
            "diameter": diameter,
            "min_x": lo[0],
            "min_y": lo[1],
            "min_z": lo[2],
            "size_x": hi[0] - lo[0],
            "size_y": hi[1] - lo[1],
            "size_z": hi[2] - lo[2],
            **symmetries(name),
        }
    info = {
        k: {kk: (float(vv) if isinstance(vv, np.floating | float) else vv) for kk, vv in v.items()}
        for k, v in info.items()
    }
    atomic_write_json(folder / "models_info.json", info)
    return info


def camera_json(k: Intrinsics) -> dict:
    return {"cx": k.cx, "cy": k.cy, "fx": k.fx, "fy": k.fy, "width": k.width, "height": k.height, "depth_scale": 1.0}


def gt_entry(name: str, camera_to_object: np.ndarray) -> dict:
    return {
        "obj_id": obj_id(name),
        "cam_R_m2c": camera_to_object[:3, :3].ravel().tolist(),
        "cam_t_m2c": (camera_to_object[:3, 3] * 1000).tolist(),
    }


def bbox(mask: np.ndarray) -> list[int]:
    cols, rows = np.flatnonzero(mask.any(axis=0)), np.flatnonzero(mask.any(axis=1))
    if len(cols) == 0:
        return [-1, -1, 0, 0]
    return [int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1)]


def read_scene(folder: Path) -> tuple[dict, dict, dict]:
    """(scene_camera, scene_gt, scene_gt_info) of one scene folder, keys as image ids (str)."""
    return tuple(
        json.loads((folder / f).read_text()) for f in ("scene_camera.json", "scene_gt.json", "scene_gt_info.json")
    )
