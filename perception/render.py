"""Rendering only the objects, in the camera's own frame, for compositing onto a background photo.

The cost of pybullet's TinyRenderer follows what it draws, so a scene of a few small objects at
1280 x 720 takes tens of milliseconds where the full cell takes hundreds. Objects are posed directly
in the OpenCV camera frame (the world of this private client), lit from a random direction with
random intensity and colour, and composited through the render's segmentation. Full masks (the
object as if nothing covered it) are rasterised from the projected mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as pb

from domains import catalogues
from domains import pose as P
from domains.buttons.catalogue import BOARDS
from domains.meshes import board_visual_files, button_files
from domains.user_objects import MeshSpec
from perception.camera import Intrinsics, gl_view


@dataclass(frozen=True)
class Light:
    direction: tuple[float, float, float]
    colour: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float


def random_light(rng: np.random.Generator) -> Light:
    # Toward the light, in the camera frame (y down, z along the view): above the table and on the
    # camera's side of it, so the visible faces are lit.
    d = np.array([rng.normal(), -abs(rng.normal()) - 0.5, -abs(rng.normal()) - 0.3])
    return Light(
        tuple(d / np.linalg.norm(d)),
        tuple(rng.uniform(0.8, 1.0, 3)),
        float(rng.uniform(0.4, 0.7)),
        float(rng.uniform(0.4, 0.8)),
        float(rng.uniform(0.05, 0.3)),
    )


def full_mask(name: str, camera_to_object: np.ndarray, k: Intrinsics) -> np.ndarray:
    """Pixels the object covers when nothing occludes it (boolean image)."""
    mask = np.zeros((k.height, k.width), np.uint8)
    v = _camera_vertices(name, camera_to_object)
    if v is not None:
        _fill_silhouette(mask, name, v, k.project(v))
    return mask.astype(bool)


def silhouette_px(name: str, camera_to_object: np.ndarray, k: Intrinsics) -> int:
    """Pixels of the object's whole silhouette, inside the image or not: BOP's px_count_all, which
    makes a part cut by the image border count as partly hidden (its visib_fract below 1)."""
    v = _camera_vertices(name, camera_to_object)
    if v is None:
        return 0
    uv = k.project(v)
    # bounded: a part so close that its silhouette spans several images is not one a camera sees
    lo = np.maximum(np.floor(uv.min(0)) - 1, [-2 * k.width, -2 * k.height]).astype(int)
    hi = np.minimum(np.ceil(uv.max(0)) + 2, [3 * k.width, 3 * k.height]).astype(int)
    size = hi - lo
    if np.any(size <= 0):
        return 0
    mask = np.zeros((size[1], size[0]), np.uint8)
    _fill_silhouette(mask, name, v, uv - lo)
    return int(np.count_nonzero(mask))


def _camera_vertices(name: str, camera_to_object: np.ndarray) -> np.ndarray | None:
    """The mesh's vertices in the camera frame, or None when any lies at or behind the camera."""
    v = catalogues.mesh(name).vertices @ camera_to_object[:3, :3].T + camera_to_object[:3, 3]
    return None if np.any(v[:, 2] <= 1e-3) else v


def _fill_silhouette(mask: np.ndarray, name: str, v: np.ndarray, uv: np.ndarray) -> None:
    """Draw the silhouette of the mesh whose camera-frame vertices are `v` into `mask`, at the mask's
    pixels `uv` (one per vertex)."""
    faces = catalogues.mesh(name).faces
    px = np.round(uv * 4).astype(np.int32)  # 2 bits of sub-pixel precision
    # A closed surface's silhouette is the union of its faces turned toward the camera: the other
    # half need not be drawn.
    a, b, c = (v[faces[:, i]] for i in range(3))
    front = np.einsum("ij,ij->i", np.cross(b - a, c - a), a) < 0
    for tri in px[faces[front]]:  # one by one: fillPoly on many overlapping polygons fills by parity
        cv2.fillConvexPoly(mask, tri, 1, lineType=cv2.LINE_8, shift=2)


def window_of(poses: dict[str, np.ndarray], k: Intrinsics, margin: int = 4) -> tuple[int, int, int, int] | None:
    """Pixel window (x0, y0, x1, y1) covering every object's projected convex hull, or None."""
    lo, hi = np.array([np.inf, np.inf]), np.array([-np.inf, -np.inf])
    for name, pose in poses.items():
        v = np.asarray(catalogues.mesh(name).convex_hull.vertices) @ pose[:3, :3].T + pose[:3, 3]
        v = v[v[:, 2] > 1e-3]
        if len(v) == 0:
            continue
        uv = k.project(v)
        lo, hi = np.minimum(lo, uv.min(axis=0)), np.maximum(hi, uv.max(axis=0))
    if not np.all(np.isfinite(lo)):
        return None
    x0, y0 = (max(0, int(np.floor(c)) - margin) for c in lo)
    x1, y1 = min(k.width, int(np.ceil(hi[0])) + margin), min(k.height, int(np.ceil(hi[1])) + margin)
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


class ObjectRenderer:
    """A private DIRECT pybullet client holding one visual body per catalogue object."""

    def __init__(self, names: list[str]):
        self.client = pb.connect(pb.DIRECT)
        self.bodies: dict[str, int] = {}
        for name in names:
            spec = catalogues.spec(name)
            if isinstance(spec, MeshSpec):  # a user's own object: its mesh, its colour or texture
                vis = pb.createVisualShape(
                    pb.GEOM_MESH, fileName=spec.mesh_file, rgbaColor=list(spec.rgba), physicsClientId=self.client
                )
                body = pb.createMultiBody(0, -1, vis, physicsClientId=self.client)
                if spec.texture:
                    tex = pb.loadTexture(spec.texture, physicsClientId=self.client)
                    pb.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=self.client)
            elif name in BOARDS:
                vis = pb.createVisualShape(
                    pb.GEOM_MESH,
                    fileName=str(board_visual_files(BOARDS[name])),
                    rgbaColor=list(BOARDS[name].rgba),
                    physicsClientId=self.client,
                )
                body = pb.createMultiBody(0, -1, vis, physicsClientId=self.client)
            else:
                obj, png = button_files(spec)
                vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj), physicsClientId=self.client)
                body = pb.createMultiBody(0, -1, vis, physicsClientId=self.client)
                tex = pb.loadTexture(str(png), physicsClientId=self.client)
                pb.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=self.client)
            self.bodies[name] = body
        self._park()

    def _park(self) -> None:
        for body in self.bodies.values():  # far behind the camera: not drawn
            pb.resetBasePositionAndOrientation(body, [0, 0, -100], [0, 0, 0, 1], physicsClientId=self.client)

    def render(self, poses: dict[str, np.ndarray], k: Intrinsics, light: Light) -> tuple[np.ndarray, np.ndarray]:
        """(rgb, segmentation) with `poses` given in the camera frame; segmentation holds body ids, -1 empty.

        Only the window that the objects' hulls project into is rendered (the same camera with its
        principal point shifted), since the renderer's cost follows the pixels it fills.
        """
        rgb = np.zeros((k.height, k.width, 3), np.uint8)
        seg = np.full((k.height, k.width), -1, np.int32)
        window = window_of(poses, k)
        if window is None:
            return rgb, seg
        x0, y0, x1, y1 = window
        sub = Intrinsics(x1 - x0, y1 - y0, k.fx, k.fy, k.cx - x0, k.cy - y0)
        self._park()
        for name, pose in poses.items():
            pos, quat = P.to_xyz_quat(pose)
            pb.resetBasePositionAndOrientation(self.bodies[name], pos, quat, physicsClientId=self.client)
        _, _, rgba, _, sub_seg = pb.getCameraImage(
            sub.width,
            sub.height,
            viewMatrix=gl_view(np.eye(4)),
            projectionMatrix=sub.gl_projection(near=0.02, far=3.0),
            renderer=pb.ER_TINY_RENDERER,
            lightDirection=list(light.direction),
            lightColor=list(light.colour),
            lightAmbientCoeff=light.ambient,
            lightDiffuseCoeff=light.diffuse,
            lightSpecularCoeff=light.specular,
            shadow=0,
            physicsClientId=self.client,
        )
        rgb[y0:y1, x0:x1] = np.asarray(rgba, np.uint8).reshape(sub.height, sub.width, 4)[:, :, :3]
        seg[y0:y1, x0:x1] = np.asarray(sub_seg, np.int32).reshape(sub.height, sub.width)
        return rgb, seg

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
