"""Your own objects: a mesh file becomes a catalogue object the cell and the dataset generator use.

`teachcell objects add NAME --mesh FILE --unit mm` stores, under the user catalogue folder
(`$TEACHCELL_OBJECTS`, default `~/.local/share/teachcell/objects`), the mesh in metres with its frame at
the centre of its bounding box (the BOP convention every shipped object follows), and an `object.json`
with its resting poses, symmetry, mass and BOP id. The resting poses are the mesh's stable poses on a
plane, each with the probability that a dropped part ends in it (trimesh's quasi-static estimate over
the convex hull from the centre of mass), so a screw is found on its head or on its side as often as
its shape makes it fall that way; nothing is guessed per object.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import trimesh

from domains import atomic
from domains.meshes import write_obj
from domains.objects import RestingPose

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
SYMMETRIES = "none, z (any turn about z), zN (N-fold about z, e.g. z6), x2 (half turn about x)"
MIN_REST_PROBABILITY = 0.01
MERGE_DEGREES = 10.0
MAX_RESTS = 6
FIRST_ID = 100  # BOP ids of user objects start here, clear of the shipped ones
DENSITY = 1200.0  # kg/m^3, a filled plastic: the mass when none is given


class ObjectError(ValueError):
    pass


def catalogue_dir() -> Path:
    return Path(os.environ.get("TEACHCELL_OBJECTS", Path.home() / ".local" / "share" / "teachcell" / "objects"))


@dataclass(frozen=True)
class MeshSpec:
    """An object defined by a mesh file rather than by parameters."""

    name: str
    mesh_file: str  # OBJ in metres, frame at the bounding-box centre
    rgba: tuple[float, float, float, float]
    symmetry: str
    rests: tuple[tuple[str, tuple[float, ...], float], ...]  # (name, 4x4 pose row-major, probability)
    mass: float
    obj_id: int
    texture: str | None = None
    pddl_type: str = "Part"

    @property
    def resting_poses(self) -> tuple[RestingPose, ...]:
        return tuple(RestingPose(n, np.array(p, float).reshape(4, 4), prob) for n, p, prob in self.rests)

    def mesh(self) -> trimesh.Trimesh:
        return trimesh.load(self.mesh_file, force="mesh", process=False)


def parse_symmetry(text: str) -> str:
    if text in ("none", "z", "x2") or re.fullmatch(r"z([2-9]|[1-9][0-9]+)", text):
        return text
    raise ObjectError(f"unknown symmetry {text!r}; valid: {SYMMETRIES}")


def stable_rests(mesh: trimesh.Trimesh, symmetry: str = "none") -> list[RestingPose]:
    """The mesh's stable poses on a plane with their probabilities, as surface-frame object poses: the
    object's origin above the surface origin, its lowest point on the surface.

    A faceted body (a cylinder meshed as a 64-gon) has one stable pose per facet where the part has
    one way to lie; poses whose upward direction, in the object's frame, differs by less than
    MERGE_DEGREES (compared by tilt alone for a part symmetric about z) are one resting pose, with
    their probabilities summed. Poses less likely than MIN_REST_PROBABILITY are then dropped and the
    rest renormalised."""
    centre = mesh.center_mass if mesh.is_watertight else mesh.convex_hull.center_mass
    transforms, probs = trimesh.poses.compute_stable_poses(mesh, center_mass=centre)
    groups: list[list[int]] = []
    ups = [t[:3, :3].T @ [0.0, 0.0, 1.0] for t in transforms]  # the object direction that points up

    def same(a: int, b: int) -> bool:
        if symmetry.startswith("z"):
            return abs(np.arccos(np.clip(ups[a][2], -1, 1)) - np.arccos(np.clip(ups[b][2], -1, 1))) < np.radians(
                MERGE_DEGREES
            )
        return np.degrees(np.arccos(np.clip(np.dot(ups[a], ups[b]), -1, 1))) < MERGE_DEGREES

    for i in range(len(transforms)):  # single linkage: a ring of facets is one group
        linked = [g for g in groups if any(same(i, j) for j in g)]
        merged = [i] + [j for g in linked for j in g]
        groups = [g for g in groups if g not in linked] + [merged]
    scored = sorted(((sum(probs[j] for j in g), max(g, key=lambda j: probs[j])) for g in groups), reverse=True)
    keep = [(p, j) for p, j in scored if p >= MIN_REST_PROBABILITY][:MAX_RESTS]
    if not keep:
        raise ObjectError("the mesh has no stable resting pose (is it a closed surface?)")
    total = sum(p for p, _ in keep)
    out = []
    for i, (p, j) in enumerate(keep):
        pose = np.eye(4)
        pose[:3, :3] = transforms[j][:3, :3]
        pose[2, 3] = -(mesh.vertices @ pose[:3, :3].T)[:, 2].min()
        tilt = np.degrees(np.arccos(np.clip(pose[2, 2], -1, 1)))
        out.append(RestingPose(f"rest{i + 1}_tilt{tilt:.0f}", pose, float(p / total)))
    return out


def add_object(
    name: str,
    mesh_file: str | Path,
    unit: str,
    symmetry: str = "none",
    texture: str | Path | None = None,
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.72, 1.0),
    mass: float | None = None,
    folder: Path | None = None,
    force: bool = False,
) -> MeshSpec:
    """Write the object into the user catalogue (atomically) and return it."""
    from domains.catalogues import SPECS

    if not re.fullmatch(r"[a-z][a-z0-9_]{0,39}", name):
        raise ObjectError(f"object name {name!r}: use lower-case letters, digits and _ (starting with a letter)")
    if name in SPECS or name == "unknown_button":
        raise ObjectError(f"object name {name!r} is a shipped object; choose another")
    if unit not in UNITS:
        raise ObjectError(f"unknown unit {unit!r}; valid: {', '.join(UNITS)}")
    symmetry = parse_symmetry(symmetry)
    mesh_file = Path(mesh_file)
    if not mesh_file.exists():
        raise ObjectError(f"{mesh_file}: no such mesh file (OBJ, STL or PLY)")
    if mesh_file.suffix.lower() not in (".obj", ".stl", ".ply"):
        raise ObjectError(f"{mesh_file}: not an OBJ, STL or PLY file")
    if texture is not None and not Path(texture).exists():
        raise ObjectError(f"{texture}: no such texture file")
    try:  # unprocessed, so the vertices along a texture seam keep their own UVs
        loaded = trimesh.load(mesh_file, force="mesh", process=False, maintain_order=True)
    except Exception as exc:  # trimesh raises many kinds on a corrupt file
        raise ObjectError(f"{mesh_file}: unreadable mesh ({exc})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ObjectError(f"{mesh_file}: no triangles in the file")
    uv = getattr(loaded.visual, "uv", None)
    if texture is not None and (uv is None or len(uv) != len(loaded.vertices)):
        raise ObjectError(f"{mesh_file}: --texture needs a mesh with texture coordinates (an OBJ with vt lines)")
    uv = np.asarray(uv) if texture is not None else None
    # without a texture the vertices are merged, so a closed part is a closed surface (volume, mass)
    mesh = loaded if uv is not None else trimesh.Trimesh(loaded.vertices, loaded.faces)
    mesh.apply_scale(UNITS[unit])
    size = mesh.extents.max()
    if not 0.002 <= size <= 1.0:
        raise ObjectError(
            f"{mesh_file}: {size * 1000:.1f} mm across in {unit}; a part for this cell is 2-1000 mm (wrong --unit?)"
        )
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    rests = stable_rests(mesh, symmetry)
    folder = (folder or catalogue_dir()) / name
    if (folder / "object.json").exists() and not force:
        raise ObjectError(f"{name} is already in the catalogue at {folder}; pass --force to replace it")
    folder.mkdir(parents=True, exist_ok=True)
    existing = [s.obj_id for s in all_objects(folder.parent).values() if s.name != name]
    obj_id = max([FIRST_ID - 1, *existing]) + 1
    mesh_path = folder / "mesh.obj"
    write_obj(mesh_path, mesh.vertices, mesh.faces, uv)
    tex_path = None
    if texture is not None:
        tex_path = folder / f"texture{Path(texture).suffix.lower()}"
        atomic.write_bytes(tex_path, Path(texture).read_bytes())
    volume = mesh.volume if mesh.is_watertight else mesh.convex_hull.volume
    spec = MeshSpec(
        name=name,
        mesh_file=str(mesh_path),
        rgba=tuple(float(c) for c in rgba),
        symmetry=symmetry,
        rests=tuple((r.name, tuple(r.pose.ravel().round(9)), round(r.probability, 6)) for r in rests),
        mass=float(mass if mass is not None else DENSITY * abs(volume)),
        obj_id=obj_id,
        texture=str(tex_path) if tex_path else None,
    )
    record = {
        "name": name,
        "source": str(mesh_file),
        "unit": unit,
        "rgba": list(spec.rgba),
        "symmetry": symmetry,
        "mass_kg": spec.mass,
        "obj_id": obj_id,
        "texture": tex_path.name if tex_path else None,
        "size_mm": (mesh.extents * 1000).round(3).tolist(),
        "rests": [{"name": n, "pose": list(p), "probability": prob} for n, p, prob in spec.rests],
    }
    atomic.write_json(folder / "object.json", record)
    _load_record.cache_clear()
    return spec


def load(name: str, folder: Path | None = None) -> MeshSpec | None:
    """A user object by name, or None when the catalogue has none of that name."""
    return _load_record((folder or catalogue_dir()) / name / "object.json")


@cache
def _load_record(path: Path) -> MeshSpec | None:
    if not path.exists():
        return None
    try:
        r = json.loads(path.read_text())
        return MeshSpec(
            name=r["name"],
            mesh_file=str(path.parent / "mesh.obj"),
            rgba=tuple(r["rgba"]),
            symmetry=r["symmetry"],
            rests=tuple((x["name"], tuple(x["pose"]), x["probability"]) for x in r["rests"]),
            mass=r["mass_kg"],
            obj_id=r["obj_id"],
            texture=str(path.parent / r["texture"]) if r.get("texture") else None,
        )
    except (KeyError, TypeError, json.JSONDecodeError) as exc:
        raise ObjectError(f"{path}: malformed object record ({exc}); re-add it with teachcell objects add") from None


def all_objects(folder: Path | None = None) -> dict[str, MeshSpec]:
    root = folder or catalogue_dir()
    if not root.is_dir():
        return {}
    return {p.name: s for p in sorted(root.iterdir()) if (s := load(p.name, folder)) is not None}


def symmetry_transforms(spec: MeshSpec) -> dict:
    """BOP models_info symmetry entries for a user object."""
    s = spec.symmetry
    if s == "z":
        return {"symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]}
    if s == "x2":
        return {"symmetries_discrete": [np.diag([1.0, -1.0, -1.0, 1.0]).ravel().tolist()]}
    if s.startswith("z"):
        n = int(s[1:])
        turns = []
        for i in range(1, n):
            c, si = np.cos(2 * np.pi * i / n), np.sin(2 * np.pi * i / n)
            turns.append([c, -si, 0, 0, si, c, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
        return {"symmetries_discrete": turns}
    return {}
