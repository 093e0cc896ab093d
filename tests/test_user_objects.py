"""`teachcell objects add`: a mesh file becomes an object the cell and the dataset generator use."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from app.cell import Cell
from app.cli import main
from app.scene import parse_scene
from domains import user_objects
from domains.meshes import button_mesh
from domains.screws.catalogue import SCREWS
from perception import bop
from perception.backgrounds import capture
from perception.dataset import DatasetConfig, generate

SCREW = "m8x50_socket"


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    """A user catalogue holding the M8x50 socket screw, added from an STL in millimetres."""
    root = tmp_path_factory.mktemp("objects")
    mesh = button_mesh(SCREWS[SCREW]).copy()
    mesh.apply_scale(1000.0)
    stl = root.parent / "screw_mm.stl"
    mesh.export(stl)
    mp = pytest.MonkeyPatch()
    mp.setenv("TEACHCELL_OBJECTS", str(root / "catalogue"))
    assert main(["objects", "add", "user_screw", "--mesh", str(stl), "--unit", "mm", "--symmetry", "z"]) == 0
    yield root / "catalogue", stl
    mp.undo()


def test_screw_on_its_side_from_its_mesh_matches_the_thesis_formula(catalogue):
    """theta_c = pi/2 - atan(r2/l1), z_c = r1 sin(theta_c) + l2 cos(theta_c) / 2: the resting pose found
    from the mesh alone is the one the thesis derived by hand."""
    spec = user_objects.load("user_screw")
    shank, head = SCREWS[SCREW].parts
    r1, r2, l1, l2 = head.radius, head.radius - shank.radius, shank.length, head.length
    theta = np.pi / 2 - np.arctan(r2 / l1)
    rests = spec.resting_poses
    assert sum(r.probability for r in rests) == pytest.approx(1.0)
    side = max(rests, key=lambda r: r.probability)  # a long screw ends up on its side nearly always
    assert side.probability > 0.9
    assert np.degrees(np.arccos(side.pose[2, 2])) == pytest.approx(np.degrees(theta), abs=0.5)
    head_centre = side.pose @ np.r_[0, 0, head.z, 1]
    assert head_centre[2] == pytest.approx(r1 * np.sin(theta) + l2 * np.cos(theta) / 2, abs=5e-4)
    assert any(abs(np.degrees(np.arccos(r.pose[2, 2])) - 180) < 1 for r in rests)  # standing on its head


def test_added_object_has_its_models_info_and_preview(catalogue):
    folder, _ = catalogue
    spec = user_objects.load("user_screw")
    info = json.loads((folder / "user_screw" / "models" / "models_info.json").read_text())[str(spec.obj_id)]
    shipped = bop.write_models(folder.parent / "shipped", [SCREW])[str(bop.OBJ_IDS[SCREW])]
    assert spec.obj_id >= user_objects.FIRST_ID
    assert info["diameter"] == pytest.approx(shipped["diameter"], abs=0.1)  # mm
    assert info["symmetries_continuous"][0]["axis"] == [0, 0, 1]
    from PIL import Image

    preview = np.asarray(Image.open(folder / "user_screw" / "preview.png").convert("L"))
    assert preview.shape[1] == 320 * len(spec.resting_poses)
    assert (preview < 200).mean() > 0.01  # the part is drawn in every tile, not an empty canvas


def test_bad_object_input_is_one_line(catalogue, tmp_path, capsys):
    _, stl = catalogue
    cases = [
        (["objects", "add", "x1", "--mesh", str(stl), "--unit", "furlong"], "unknown unit 'furlong'"),
        (["objects", "add", "x2", "--mesh", str(tmp_path / "no.stl"), "--unit", "mm"], "no such mesh file"),
        (["objects", "add", "red_button", "--mesh", str(stl), "--unit", "mm"], "is a shipped object"),
        (["objects", "add", "x3", "--mesh", str(stl), "--unit", "m"], "wrong --unit?"),
        (["objects", "add", "x4", "--mesh", str(stl), "--unit", "mm", "--symmetry", "spin"], "unknown symmetry"),
        (["objects", "add", "user_screw", "--mesh", str(stl), "--unit", "mm"], "pass --force"),
    ]
    for argv, message in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err, err


def test_the_cell_and_the_dataset_use_the_added_object(catalogue, tmp_path):
    spec = parse_scene({"seed": 1, "objects": {"board3": {"xy": [0.44, 0.13]}, "user_screw": {"xy": [0.5, -0.12]}}})
    with Cell(spec) as cell:
        cell.wait(0.5)
        pose = cell.pose("user_screw")
        backgrounds, _ = capture(cell, 3, "near", seed=0)
    tilt = np.degrees(np.arccos(pose[2, 2]))
    assert tilt == pytest.approx(87.1, abs=3)  # settled on its side, as its resting pose says
    lowest = (np.asarray(button_mesh(SCREWS[SCREW]).vertices) @ pose[:3, :3].T + pose[:3, 3])[:, 2].min()
    assert abs(lowest) < 1.5e-3
    summary = generate(tmp_path / "ds", backgrounds, DatasetConfig(objects="buttons+user_screw", n=4, seed=3))
    assert summary["labels"].get("user_screw", 0) >= 3
    oid = user_objects.load("user_screw").obj_id
    ids = {
        g["obj_id"]
        for f in (tmp_path / "ds").glob("*/*/scene_gt.json")
        for im in json.loads(f.read_text()).values()
        for g in im
    }
    assert oid in ids
    info = json.loads((tmp_path / "ds" / "models" / "models_info.json").read_text())
    assert str(oid) in info and (tmp_path / "ds" / "models" / f"obj_{oid:06d}.ply").exists()


def _tile_obj(path):
    """A 40 x 40 x 10 mm tile (OBJ in mm) whose top face carries the whole texture."""
    v, vt, faces = [], [], []

    def quad(points, uv):
        base = len(v)
        v.extend(points)
        vt.extend(uv)
        faces.extend([(base, base + 1, base + 2), (base, base + 2, base + 3)])

    a, h = 20, 5
    quad([(-a, -a, h), (a, -a, h), (a, a, h), (-a, a, h)], [(0, 0), (1, 0), (1, 1), (0, 1)])
    quad([(-a, -a, -h), (-a, a, -h), (a, a, -h), (a, -a, -h)], [(0.01, 0.01)] * 4)
    corners = [(-a, -a), (a, -a), (a, a), (-a, a)]
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1], strict=True):
        quad([(x0, y0, -h), (x1, y1, -h), (x1, y1, h), (x0, y0, h)], [(0.01, 0.01)] * 4)
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"vt {s} {t}" for s, t in vt]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_textured_object_is_drawn_with_its_texture(catalogue, tmp_path, capsys):
    import cv2
    from PIL import Image

    obj = _tile_obj(tmp_path / "tile.obj")
    tex = np.zeros((64, 64, 3), np.uint8)
    tex[:] = (0, 0, 255)  # BGR: red, with a blue half
    tex[:, :32] = (255, 0, 0)
    cv2.imwrite(str(tmp_path / "tile.png"), tex)
    assert (
        main(
            ["objects", "add", "user_tile", "--mesh", str(obj), "--unit", "mm", "--texture", str(tmp_path / "tile.png")]
        )
        == 0
    )
    spec = user_objects.load("user_tile")
    flat = max(spec.resting_poses, key=lambda r: r.pose[2, 2])  # lying with its textured face up
    assert flat.pose[2, 2] > 0.99 and flat.pose[2, 3] == pytest.approx(0.005, abs=1e-6)
    tiles = np.asarray(Image.open(Path(spec.mesh_file).parent / "preview.png").convert("RGB")).astype(int)
    up = tiles[:, 320 * spec.resting_poses.index(flat) :][:, :320]
    red = (up[..., 0] > 150) & (up[..., 2] < 80)
    blue = (up[..., 2] > 150) & (up[..., 0] < 80)
    assert red.sum() > 500 and blue.sum() > 500
    plain = tmp_path / "plain.stl"
    trimesh.creation.box((40.0, 40.0, 10.0)).export(plain)
    assert (
        main(
            [
                "objects",
                "add",
                "user_plain",
                "--mesh",
                str(plain),
                "--unit",
                "mm",
                "--texture",
                str(tmp_path / "tile.png"),
            ]
        )
        == 2
    )
    assert "needs a mesh with texture coordinates" in capsys.readouterr().err
