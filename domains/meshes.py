"""Meshes and textures of the catalogue's objects, generated with trimesh and written as files.

pybullet only loads meshes and textures from disk, so they are generated once per geometry into a
cache folder, named by a hash of the parameters that made them: a changed dimension can never be
served a stale file. Visual meshes carry UVs so a face design (the arrow) is a texture, crisp at any
distance, while every other surface maps to the texture's uniform body-coloured border.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import astuple
from pathlib import Path

import cv2
import numpy as np
import trimesh

from domains import atomic
from domains.objects import BoardSpec, ButtonSpec

SECTIONS = 64  # facets of a button's surface of revolution
HOLE_SECTIONS = 64  # facets of a board's hole; the polygon circumscribes the nominal circle so the
# stated clearance is the smallest clearance anywhere around the hole. (Fewer facets do not make a
# seated button cheaper: pybullet's cylinder-vs-trimesh test costs about 0.8 ms a step either way.)
TEXTURE_PX = 256
MARKER_PX = 240  # black part of the marker in the texture, pixels
MARKER_DICT = cv2.aruco.DICT_4X4_50


def cache_dir(kind: str = "meshes") -> Path:
    """The user's cache for what teachcell derives and keeps (meshes; posenet's exported graphs):
    `TEACHCELL_CACHE`, else ~/.cache/teachcell."""
    root = Path(os.environ.get("TEACHCELL_CACHE", Path.home() / ".cache" / "teachcell")) / kind
    root.mkdir(parents=True, exist_ok=True)
    return root


def _key(*parts) -> str:
    return hashlib.sha1(repr(parts).encode()).hexdigest()[:12]


def _atomic_write_image(path: Path, image: np.ndarray) -> None:
    tmp = path.with_name(path.stem + f".{os.getpid()}.tmp{path.suffix}")
    cv2.imwrite(str(tmp), image)
    tmp.replace(path)


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray, uvs: np.ndarray | None = None) -> Path:
    """Wavefront OBJ with optional per-vertex UVs (one UV per vertex, faces index both alike)."""
    lines = [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in vertices]
    if uvs is not None:
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in uvs]
        lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path


def _revolve(profile: list[tuple[float, float]], sections: int = SECTIONS) -> trimesh.Trimesh:
    return trimesh.creation.revolve(np.asarray(profile, float), sections=sections)


def board_mesh(spec: BoardSpec) -> trimesh.Trimesh:
    """Block minus blind holes, each with a 45-degree chamfer at its mouth."""
    sx, sy, sz = spec.size
    block = trimesh.creation.box((sx, sy, sz))
    top = sz / 2
    r, c = spec.hole_radius, spec.chamfer
    cutter = _revolve(
        [
            (0.0, top - spec.hole_depth),
            (r, top - spec.hole_depth),
            (r, top - c),
            (r + c + 0.002, top + 0.002),
            (0.0, top + 0.002),
        ]
    )
    cutters = [cutter.copy().apply_translation(off[:3, 3] * [1, 1, 0]) for off in spec.slot_offsets().values()]
    return trimesh.boolean.difference([block, *cutters], engine="manifold")


def button_mesh(spec: ButtonSpec) -> trimesh.Trimesh:
    """Solid of revolution of the coaxial cylinder stack, closed at both ends (a prism head, such as a
    screw's hex head, is a separate closed piece laid on the body: the two need not be fused)."""
    parts = spec.parts[:-1] if spec.head_sections else spec.parts
    z0 = -spec.height / 2
    profile = [(0.0, z0)]
    for part in parts:
        a, b = part.z - part.length / 2, part.z + part.length / 2
        profile += [(part.radius, a), (part.radius, b)]
    profile.append((0.0, parts[-1].z + parts[-1].length / 2))
    body = _revolve(profile)
    if not spec.head_sections:
        return body
    head = spec.head  # its radius is the prism's circumradius
    prism = trimesh.creation.cylinder(radius=head.radius, height=head.length, sections=spec.head_sections)
    prism.apply_translation([0, 0, head.z])
    return trimesh.util.concatenate([body, prism])


def button_texture(spec: ButtonSpec) -> np.ndarray:
    """Square texture: body colour everywhere, the face design inside the inscribed circle."""
    n = TEXTURE_PX
    body = tuple(int(255 * c) for c in spec.body_rgba[2::-1])  # BGR
    img = np.full((n, n, 3), body, np.uint8)
    centre, radius = (n // 2, n // 2), n // 2 - 2
    if spec.face == "red":
        cv2.circle(img, centre, radius, (30, 30, 200), -1, cv2.LINE_AA)
    elif spec.face == "arrow":
        cv2.circle(img, centre, radius, (25, 25, 25), -1, cv2.LINE_AA)
        pts = (
            np.array([[0.5, 0.15], [0.8, 0.48], [0.62, 0.48], [0.62, 0.85], [0.38, 0.85], [0.38, 0.48], [0.2, 0.48]])
            * n
        )
        cv2.fillPoly(img, [pts.astype(np.int32)], (240, 240, 240), cv2.LINE_AA)
    elif spec.face == "safety":  # a red mushroom head
        cv2.circle(img, centre, radius, (20, 20, 210), -1, cv2.LINE_AA)
    return img  # "plain": the body colour all over (screws)


def _face_uvs(spec: ButtonSpec, mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split off the top face so it gets planar UVs over the design; the rest maps to the border."""
    top = spec.height / 2
    normals = mesh.face_normals
    centres = mesh.triangles_center
    is_face = (normals[:, 2] > 0.99) & (np.abs(centres[:, 2] - top) < 1e-6)
    verts, faces, uvs = [], [], []
    r_face = spec.head.radius
    for tri, face_flag in zip(mesh.faces, is_face, strict=True):
        base = len(verts)
        for vi in tri:
            v = mesh.vertices[vi]
            verts.append(v)
            if face_flag:
                uvs.append(
                    (0.5 + 0.5 * v[0] / r_face * (1 - 4 / TEXTURE_PX), 0.5 + 0.5 * v[1] / r_face * (1 - 4 / TEXTURE_PX))
                )
            else:
                uvs.append((0.004, 0.004))
        faces.append((base, base + 1, base + 2))
    return np.array(verts), np.array(faces), np.array(uvs)


def _board_obj(spec: BoardSpec, make, *variant: str) -> Path:
    path = cache_dir() / f"{spec.name}_{_key(astuple(spec), HOLE_SECTIONS, 'circumscribed', *variant)}.obj"
    if not path.exists():
        mesh = make(spec)
        write_obj(path, mesh.vertices, mesh.faces)
    return path


def board_files(spec: BoardSpec) -> Path:
    """OBJ of the board as the static concave collision mesh."""
    return _board_obj(spec, board_mesh)


def board_visual_files(spec: BoardSpec) -> Path:
    """OBJ of the board for the renderers: the same surface with its top re-triangulated compactly."""
    return _board_obj(spec, board_render_mesh, "rings8")


def board_render_mesh(spec: BoardSpec) -> trimesh.Trimesh:
    """`board_mesh` with its top face re-triangulated into compact triangles.

    The boolean leaves the top as long slivers fanning from the hole rims to the board's corners, and
    pybullet's TinyRenderer scans every triangle's whole bounding box: those slivers made a board cost
    four times a plain block of its size. Here the top is tiled with one cell per hole (cell edges
    midway between holes and on the board's edges), and each cell's ring between its rectangle and the
    hole's rim is zipped by angle, so every triangle spans a short arc. The rim keeps the boolean's own
    vertices and a shared cell edge carries the points of both cells, so no T-junction opens a crack.
    """
    mesh = board_mesh(spec)
    sx, sy, sz = spec.size
    top = sz / 2
    on_top = (mesh.face_normals[:, 2] > 1 - 1e-9) & (np.abs(mesh.triangles_center[:, 2] - top) < 1e-7)
    edges = trimesh.grouping.group_rows(np.sort(mesh.faces[on_top][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), 1), 1)
    rim = np.unique(np.sort(mesh.faces[on_top][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), 1)[edges])
    centres = [off[:3, 3] for off in spec.slot_offsets().values()]
    xs = sorted({round(float(c[0]), 9) for c in centres})
    ys = sorted({round(float(c[1]), 9) for c in centres})

    def bounds(values: list[float], v: float, half: float) -> tuple[float, float]:
        i = values.index(round(float(v), 9))
        lo = -half if i == 0 else (values[i - 1] + values[i]) / 2
        hi = half if i == len(values) - 1 else (values[i] + values[i + 1]) / 2
        return lo, hi

    cells = []
    for c in centres:
        near = rim[np.linalg.norm(mesh.vertices[rim, :2] - c[:2], axis=1) < min(sx, sy) / 2]
        near = near[np.argsort(np.arctan2(*(mesh.vertices[near, :2] - c[:2]).T[::-1]))]
        x0, x1 = bounds(xs, c[0], sx / 2)
        y0, y1 = bounds(ys, c[1], sy / 2)
        cells.append((c[:2], near, (x0, y0, x1, y1)))
    # Boundary points of every cell: its corners and, on each edge, where its rim's rays meet it.
    border: list[np.ndarray] = []
    for c, near, box in cells:
        border += [np.array([x, y]) for x in box[0::2] for y in box[1::2]]
        border += [_ray_to_box(c, mesh.vertices[v, :2] - c, box) for v in near]
    border_xy = np.unique(np.round(np.array(border), 9), axis=0)
    vertices = [mesh.vertices, np.column_stack([border_xy, np.full(len(border_xy), top)])]
    n_vertices = len(mesh.vertices) + len(border_xy)
    faces = [mesh.faces[~on_top]]
    for c, near, (x0, y0, x1, y1) in cells:
        rim_xy = mesh.vertices[near, :2]
        ends = np.array([_ray_to_box(c, v - c, (x0, y0, x1, y1)) for v in rim_xy])
        end_ids = len(mesh.vertices) + np.array([_row(border_xy, e) for e in ends])
        # Concentric rings from the rim out to the cell's edge, spaced like the rim's own points, so
        # the ring's quads come out near square.
        spacing = np.linalg.norm(np.diff(rim_xy, axis=0, append=rim_xy[:1]), axis=1).mean()
        steps = max(1, int(np.ceil(np.linalg.norm(ends - rim_xy, axis=1).max() / (8 * spacing))))
        rings = [near]
        for k in range(1, steps):
            xy = rim_xy + (ends - rim_xy) * k / steps
            vertices.append(np.column_stack([xy, np.full(len(xy), top)]))
            rings.append(n_vertices + np.arange(len(xy)))
            n_vertices += len(xy)
        rings.append(end_ids)
        for a, b in zip(rings[:-1], rings[1:], strict=True):
            a1, b1 = np.roll(a, -1), np.roll(b, -1)
            faces += [np.column_stack([a, b, b1]), np.column_stack([a, b1, a1])]
        on_edge = (
            (border_xy[:, 0] >= x0 - 1e-9)
            & (border_xy[:, 0] <= x1 + 1e-9)
            & (border_xy[:, 1] >= y0 - 1e-9)
            & (border_xy[:, 1] <= y1 + 1e-9)
        ) & (
            (np.abs(border_xy[:, 0] - x0) < 1e-9)
            | (np.abs(border_xy[:, 0] - x1) < 1e-9)
            | (np.abs(border_xy[:, 1] - y0) < 1e-9)
            | (np.abs(border_xy[:, 1] - y1) < 1e-9)
        )
        outer = np.flatnonzero(on_edge)
        # The ring's last loop lies on the cell's edge; the corners and a neighbour's edge points
        # close it (zero-area triangles along an edge keep the mesh free of T-junctions).
        faces.append(_zip_ring(c, end_ids, ends, len(mesh.vertices) + outer, border_xy[outer]))
    return trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False)


def _row(table: np.ndarray, point: np.ndarray) -> int:
    return int(np.argmin(np.linalg.norm(table - point, axis=1)))


def _ray_to_box(c: np.ndarray, d: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """Where the ray from `c` along `d` leaves the rectangle (x0, y0, x1, y1) holding `c`."""
    x0, y0, x1, y1 = box
    ts = []
    for lo, hi, ci, di in ((x0, x1, c[0], d[0]), (y0, y1, c[1], d[1])):
        if abs(di) > 1e-12:
            ts.append(((hi if di > 0 else lo) - ci) / di)
    return c + min(ts) * d


def _zip_ring(c, inner_ids, inner_xy, outer_ids, outer_xy) -> np.ndarray:
    """Triangles (counter-clockwise seen from +z) filling the ring between an inner loop and an outer
    loop around `c`, walking both by angle and always advancing the one whose next point comes first."""
    a_in = np.arctan2(*(inner_xy - c).T[::-1])
    a_out = np.arctan2(*(outer_xy - c).T[::-1])
    oi, oo = np.argsort(a_in), np.argsort(a_out)
    inner_ids, a_in = np.asarray(inner_ids)[oi], a_in[oi]
    outer_ids, a_out = np.asarray(outer_ids)[oo], a_out[oo]
    start = int(np.argmin(np.abs(np.angle(np.exp(1j * (a_out - a_in[0]))))))
    outer_ids = np.roll(outer_ids, -start)
    a_out = np.unwrap(np.roll(a_out, -start))
    a_in = np.unwrap(a_in)
    a_out += 2 * np.pi * np.round((a_in[0] - a_out[0]) / (2 * np.pi))
    ni, no = len(inner_ids), len(outer_ids)
    tris, i, j = [], 0, 0
    while i < ni or j < no:
        next_in = a_in[i + 1] if i + 1 < ni else a_in[0] + 2 * np.pi
        next_out = a_out[j + 1] if j + 1 < no else a_out[0] + 2 * np.pi
        if j >= no or (i < ni and next_in <= next_out):
            tris.append((inner_ids[(i + 1) % ni], inner_ids[i], outer_ids[j % no]))
            i += 1
        else:
            tris.append((inner_ids[i % ni], outer_ids[j], outer_ids[(j + 1) % no]))
            j += 1
    tris = [t for t in tris if len(set(t)) == 3]
    return np.array(tris)


def button_files(spec: ButtonSpec) -> tuple[Path, Path]:
    """(visual OBJ with UVs, texture PNG) of a button."""
    key = _key(astuple(spec), SECTIONS, TEXTURE_PX)
    obj = cache_dir() / f"{spec.name}_{key}.obj"
    png = cache_dir() / f"{spec.name}_{key}.png"
    if not png.exists():
        _atomic_write_image(png, button_texture(spec))
    if not obj.exists():
        v, f, uv = _face_uvs(spec, button_mesh(spec))
        write_obj(obj, v, f, uv)
    return obj, png


def marker_image(marker_id: int) -> np.ndarray:
    """The printed marker with a white quiet zone of one cell around it, as a square grey image."""
    dictionary = cv2.aruco.getPredefinedDictionary(MARKER_DICT)
    inner = cv2.aruco.generateImageMarker(dictionary, marker_id, MARKER_PX)
    cell = MARKER_PX // (4 + 2)
    return cv2.copyMakeBorder(inner, cell, cell, cell, cell, cv2.BORDER_CONSTANT, value=255)


def marker_files(marker_id: int, size: float) -> tuple[Path, Path, float]:
    """(OBJ quad, texture PNG, printed side including the quiet zone) for a marker of black side `size`."""
    img = marker_image(marker_id)
    printed = size * img.shape[0] / MARKER_PX
    key = _key(marker_id, size, img.shape)
    obj = cache_dir() / f"marker{marker_id}_{key}.obj"
    png = cache_dir() / f"marker{marker_id}_{key}.png"
    if not png.exists():
        _atomic_write_image(png, cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    if not obj.exists():
        h = printed / 2
        verts = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
        # Image row 0 (top of the printed marker) lies at +y so the marker reads upright from above.
        uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
        write_obj(obj, verts, np.array([[0, 1, 2], [0, 2, 3]]), uvs)
    return obj, png, printed


def surface_image(rgb, grain: float, seed: int, px: int = 1024) -> np.ndarray:
    """A table top's texture (BGR): wood-like bands bent by low-frequency noise plus fine speckle, their
    strength `grain`, around the base colour `rgb` (0-1)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:px, 0:px].astype(np.float32) / px
    bend = cv2.resize(rng.normal(0, 1, (8, 8)).astype(np.float32), (px, px), interpolation=cv2.INTER_CUBIC)
    bands = np.sin(2 * np.pi * (rng.uniform(10, 30) * y + 0.6 * bend + 0.05 * x))
    speckle = cv2.GaussianBlur(rng.normal(0, 1, (px, px)).astype(np.float32), (0, 0), 1.2)
    shade = 1.0 + grain * (0.18 * bands + 0.10 * speckle)
    img = np.clip(np.asarray(rgb, np.float32)[::-1][None, None, :] * shade[..., None] * 255, 0, 255)
    return img.astype(np.uint8)


def surface_files(rgb, grain: float, seed: int, size: tuple[float, float]) -> tuple[Path, Path]:
    """(OBJ quad of `size` (m) centred on its origin, texture PNG) for a textured table top."""
    key = _key(tuple(round(float(c), 4) for c in rgb), round(grain, 4), seed, size)
    obj, png = cache_dir() / f"surface_{key}.obj", cache_dir() / f"surface_{key}.png"
    if not png.exists():
        _atomic_write_image(png, surface_image(rgb, grain, seed))
    if not obj.exists():
        hx, hy = size[0] / 2, size[1] / 2
        verts = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]])
        uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
        write_obj(obj, verts, np.array([[0, 1, 2], [0, 2, 3]]), uvs)
    return obj, png


def model_points(spec: ButtonSpec | BoardSpec, n: int = 500, seed: int = 0) -> np.ndarray:
    """`n` points on the object's surface (object frame, metres), the model points of pose metrics."""
    mesh = button_mesh(spec) if isinstance(spec, ButtonSpec) else board_mesh(spec)
    points, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(points)
