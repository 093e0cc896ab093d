"""AR dataset generation: placement formulas, resting and overlap, marker poses, face visibility,
BOP output checked against its own masks, skipped photos, resume."""

from __future__ import annotations

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

from app.cell import Cell
from app.cli import main
from app.scene import SceneSpec
from domains import pose as P
from domains.buttons.catalogue import BUTTONS, RED_BUTTON
from perception import bop
from perception.backgrounds import CalibrationError, capture, load_backgrounds, load_calibration
from perception.dataset import DatasetConfig, generate
from perception.placement import PlacementConfig, PlacementLog, compose, footprint, lowest_point, place_objects
from perception.visibility import face_angle, face_visible


@pytest.fixture(scope="module")
def empty_cell():
    cell = Cell(SceneSpec(seed=0, placements=()))
    yield cell
    cell.close()


@pytest.fixture(scope="module")
def backgrounds(empty_cell):
    usable, skipped = capture(empty_cell, 5, "near", seed=2)
    assert not skipped
    return usable


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, backgrounds):
    out = tmp_path_factory.mktemp("ds")
    summary = generate(out, backgrounds, DatasetConfig(n=10, seed=4))
    return out, summary


def test_placement_formula_by_hand():
    surface = P.make((0.1, 0.2, 0.5), P.rot_x(np.pi / 2))  # a wall-like surface, to exercise R_s
    correction = P.make((0.0, 0.0, 0.016), P.rot_x(0.3))
    T = compose(surface, 0.03, -0.02, np.pi / 2, correction)
    # t = t_s + R_s t_r + R_s R_r t_c, worked by hand: R_s t_r = (0.03, 0, -0.02); R_s R_r t_c = (0, -0.016, 0)
    assert np.allclose(T[:3, 3], [0.13, 0.184, 0.48])
    assert np.allclose(T[:3, :3], P.rot_x(np.pi / 2) @ P.rot_z(np.pi / 2) @ P.rot_x(0.3))


def test_placed_objects_rest_on_the_surface_and_do_not_overlap():
    for seed in range(20):
        placed = place_objects(
            ["board2", "board3", *BUTTONS], np.random.default_rng(seed), PlacementConfig(), PlacementLog()
        )
        free = [p for p in placed if p.slot is None]
        for p in free:
            assert abs(lowest_point(p.name, p.on_surface)) < 5e-4, (seed, p.name, p.resting)
        for i, a in enumerate(free):
            for b in free[i + 1 :]:
                assert not footprint(a.name, a.on_surface).intersects(footprint(b.name, b.on_surface))
        for p in placed:
            if p.slot is not None:
                board = next(q for q in placed if q.name == p.slot.split("_slot")[0])
                slot = (
                    __import__("domains.buttons.catalogue", fromlist=["BOARDS"])
                    .BOARDS[board.name]
                    .slot_poses(board.on_surface)[p.slot]
                )
                assert np.allclose(p.on_surface, BUTTONS[p.name].seated_pose(slot))


def test_marker_pose_is_recovered_from_captured_photos(backgrounds):
    for b in backgrounds:
        dp, dr = P.error(b.table, b.table_truth)
        assert dp < 0.002 and dr < np.radians(1.0), (b.source, dp, np.degrees(dr))


def test_face_visibility_on_constructed_poses():
    b = RED_BUTTON.face_centre
    above = P.make((0, 0, 0.3), P.rot_x(np.pi))  # camera looking down the button's axis at its face
    assert face_angle(above, b) == pytest.approx(np.pi) and face_visible(above, b)
    from_below = P.make((0, 0, 0.3))  # looking at its bottom
    assert not face_visible(from_below, b)
    side_on = P.make((0, 0, 0.3), P.rot_x(np.pi / 2))  # axis across the view: face seen edge-on
    assert face_angle(side_on, b) < np.pi / 2 + np.radians(5) and not face_visible(side_on, b)


def test_bop_files_parse_agree_and_masks_hold_the_projected_model(dataset):
    out, summary = dataset
    assert sum(summary["images_per_split"].values()) == 10
    info = json.loads((out / "models" / "models_info.json").read_text())
    assert set(info) == {"1", "2", "3", "4", "5", "6"} and all(v["diameter"] > 0 for v in info.values())
    assert "symmetries_continuous" in info["3"] and "symmetries_discrete" in info["1"] and len(info["4"]) == 7
    images = 0
    for split in ("train", "val", "test"):
        for scene in sorted((out / split).glob("*")):
            cams, gts, infos = bop.read_scene(scene)
            sem = json.loads((scene / "scene_semantic_gt.json").read_text())
            assert set(cams) == set(gts) == set(infos) == set(sem)
            for im, gt in gts.items():
                images += 1
                K = np.array(cams[im]["cam_K"]).reshape(3, 3)
                assert len(list((scene / "mask").glob(f"{int(im):06d}_*.png"))) == len(gt) == len(infos[im])
                for g, (entry, gi) in enumerate(zip(gt, infos[im], strict=True)):
                    mask = cv2.imread(str(scene / "mask" / f"{int(im):06d}_{g:06d}.png"), cv2.IMREAD_GRAYSCALE) > 0
                    name = next(n for n, i in bop.OBJ_IDS.items() if i == entry["obj_id"])
                    pts = bop.model_mesh(name).sample(300, seed=0) if hasattr(bop.model_mesh(name), "sample") else None
                    R = np.array(entry["cam_R_m2c"]).reshape(3, 3)
                    t = np.array(entry["cam_t_m2c"]) / 1000
                    uv, _ = cv2.projectPoints(np.asarray(pts) @ R.T + t, np.zeros(3), np.zeros(3), K, np.zeros(5))
                    uv = np.round(uv.reshape(-1, 2)).astype(int)
                    inside = (uv[:, 0] >= 0) & (uv[:, 0] < mask.shape[1]) & (uv[:, 1] >= 0) & (uv[:, 1] < mask.shape[0])
                    hits = mask[uv[inside, 1], uv[inside, 0]]
                    assert hits.mean() > 0.95, (scene, im, name)
                    # BOP's counts: the silhouette in the image, and all of it (the border cuts some parts)
                    assert gi["px_count_valid"] == int(mask.sum()) <= gi["px_count_all"]
                    assert 0 <= gi["visib_fract"] <= gi["px_count_valid"] / gi["px_count_all"] + 1e-9
    assert images == 10
    assert (out / "preview.png").exists() and (out / "dataset.json").exists()


def test_a_part_cut_by_the_image_border_counts_as_partly_hidden(empty_cell):
    """BOP's visib_fract is of the whole silhouette, so a board half out of the picture is half visible
    (and a target an evaluation may ignore), not wholly visible because all of what is in it is seen."""
    from perception.render import full_mask, silhouette_px

    k = empty_cell.scene.camera.intrinsics
    facing = np.diag([1.0, -1.0, -1.0, 1.0])  # the board's top toward the camera
    z = 0.4
    inside, cut = facing.copy(), facing.copy()
    inside[:3, 3] = (0.0, 0.0, z)
    cut[:3, 3] = (-k.cx * z / k.fx, 0.0, z)  # its centre on the image's left border
    whole = silhouette_px("board3", inside, k)
    assert whole == int(full_mask("board3", inside, k).sum()) > 1000
    in_view = int(full_mask("board3", cut, k).sum())
    assert 0.4 < in_view / silhouette_px("board3", cut, k) < 0.6
    # all of it: what a camera with the same lens and a sensor twice as wide, extending to the left, sees
    wider = replace(k, width=2 * k.width, cx=k.cx + k.width)
    assert silhouette_px("board3", cut, k) == int(full_mask("board3", cut, wider).sum())


def test_a_killed_run_resumes_to_the_same_dataset(tmp_path, backgrounds, dataset):
    out, _ = dataset
    again = tmp_path / "again"
    generate(again, backgrounds, DatasetConfig(n=10, seed=4))
    for rec in sorted((again / ".records").glob("*.json"))[::3]:  # lose a third of the work
        rec.unlink()
    generate(again, backgrounds, DatasetConfig(n=10, seed=4))
    for split in ("train", "val", "test"):
        for scene in (out / split).glob("*"):
            other = again / split / scene.name
            assert (scene / "scene_gt.json").read_text() == (other / "scene_gt.json").read_text()
            for png in (scene / "rgb").glob("*.jpg"):
                assert np.array_equal(cv2.imread(str(png)), cv2.imread(str(other / "rgb" / png.name)))


def test_photos_without_marker_and_corrupt_files_are_skipped_and_listed(tmp_path, empty_cell):
    k = empty_cell.scene.camera.intrinsics
    good = empty_cell.render(
        camera_pose=__import__("perception.camera", fromlist=["look_at"]).look_at(
            empty_cell.marker_pose()[:3, 3] + [0.15, 0.1, 0.25], empty_cell.marker_pose()[:3, 3]
        )
    ).rgb
    away = empty_cell.render(
        camera_pose=__import__("perception.camera", fromlist=["look_at"]).look_at([0.9, 0.4, 0.3], [1.6, 0.9, 0.3])
    ).rgb
    cv2.imwrite(str(tmp_path / "a_good.png"), cv2.cvtColor(good, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(tmp_path / "b_no_marker.png"), cv2.cvtColor(away, cv2.COLOR_RGB2BGR))
    (tmp_path / "c_corrupt.png").write_bytes(b"\x89PNG not really")
    usable, skipped = load_backgrounds(tmp_path, k, 0, 0.06)
    assert [u.source.split("/")[-1] for u in usable] == ["a_good.png"]
    reasons = {f.split("/")[-1]: why for f, why in skipped}
    assert reasons["b_no_marker.png"].startswith("no marker 0 found")
    assert reasons["c_corrupt.png"] == "not a readable image"


def test_calibration_files_and_a_missing_one(tmp_path, capsys):
    fs = cv2.FileStorage(str(tmp_path / "cal.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1280)
    fs.write("image_height", 720)
    fs.write("camera_matrix", np.array([[600.0, 0, 640], [0, 601.0, 360], [0, 0, 1]]))
    fs.write("distortion_coefficients", np.array([0.1, -0.05, 0, 0, 0.01]))
    fs.release()
    k = load_calibration(tmp_path / "cal.yaml")
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (1280, 720, 600.0, 601.0, 640.0, 360.0)
    assert k.distortion[0] == pytest.approx(0.1)
    (tmp_path / "cal.json").write_text(
        json.dumps({"K": [[500, 0, 320], [0, 500, 240], [0, 0, 1]], "D": [0, 0, 0, 0, 0], "width": 640, "height": 480})
    )
    assert load_calibration(tmp_path / "cal.json").fx == 500
    with pytest.raises(CalibrationError, match="no such calibration file") as info:
        load_calibration(tmp_path / "missing.yaml")
    assert "\n" not in str(info.value)
    assert main(["dataset", "generate", "--backgrounds", str(tmp_path), "--n", "1", "--out", str(tmp_path / "o")]) == 2
    assert "needs --calibration" in capsys.readouterr().err


def test_domain_randomised_mode_renders_free_objects_over_random_shapes(tmp_path):
    from perception.camera import AZURE_KINECT_1280x720
    from perception.dataset import random_backgrounds

    k = AZURE_KINECT_1280x720.scaled(0.5)
    backgrounds = random_backgrounds(k, 3, seed=1)
    assert backgrounds[0].image.std() > 30  # shapes and texture, not a flat colour
    summary = generate(tmp_path, backgrounds, DatasetConfig(n=3, seed=1, mode="dr"))
    assert summary["placement"]["attempts"] == 0  # no table: nothing is placed on a surface
    gts = [
        g
        for split in ("train", "val", "test")
        for s in (tmp_path / split).glob("*")
        for g in bop.read_scene(s)[1].values()
    ]
    tilts = [np.degrees(np.arccos(abs(np.array(e["cam_R_m2c"]).reshape(3, 3)[1, 2]))) for g in gts for e in g]
    assert len(tilts) >= 6 and np.std(tilts) > 10  # orientations free in 6D, not resting poses


@pytest.mark.parametrize("name", ["m8x50_socket", "m8x25_socket", "m6x30_hex"])
def test_screw_on_its_side_matches_the_thesis_formula(name):
    """theta_c = pi/2 - atan(r2 / l1), head-centre height z_c = r1 sin(theta_c) + l2 cos(theta_c) / 2, with
    r1 the head radius, r2 its overhang over the shank, l1 the shank length and l2 the head length."""
    from domains.screws.catalogue import SCREWS

    s = SCREWS[name]
    shank, head = s.parts
    r1, r2, l1, l2 = head.radius, head.radius - shank.radius, shank.length, head.length
    theta = np.pi / 2 - np.arctan(r2 / l1)
    side = {r.name: r.pose for r in s.resting_poses}["side"]
    assert np.degrees(np.arccos(side[2, 2])) == pytest.approx(np.degrees(theta), abs=1e-6)
    head_centre = side @ np.r_[0, 0, head.z, 1]
    assert head_centre[2] == pytest.approx(r1 * np.sin(theta) + l2 * np.cos(theta) / 2, abs=1e-9)


def test_screw_set_labels_four_screws_and_renders_the_decoy_unlabelled(tmp_path, backgrounds):
    summary = generate(tmp_path, backgrounds, DatasetConfig(objects="screws", n=3, seed=2))
    assert set(summary["labels"]) <= {"m6x30_hex", "m8x16_round", "m8x25_socket", "m8x50_socket"}
    assert "m4x40_countersunk" not in summary["labels"]
    info = json.loads((tmp_path / "models" / "models_info.json").read_text())
    assert set(info) == {"11", "12", "13", "14"} and len(info["11"]["symmetries_discrete"]) == 5


@pytest.mark.parametrize("name", ["board2", "board3"])
def test_board_render_mesh_draws_the_same_board_without_slivers(name):
    """The renderers' board has the boolean's surface (same area, same top rim) but compact top
    triangles, and seen from above it covers the same pixels: no crack, no hole filled."""
    import pybullet as pb
    import trimesh

    from domains.buttons.catalogue import BOARDS
    from domains.meshes import board_files, board_mesh, board_render_mesh, board_visual_files
    from perception.camera import Intrinsics, gl_view

    spec = BOARDS[name]
    solid, render = board_mesh(spec), board_render_mesh(spec)
    assert render.area == pytest.approx(solid.area, rel=1e-6)
    top = spec.size[2] / 2
    on_top = (np.abs(render.triangles_center[:, 2] - top) < 1e-7) & (render.area_faces > 1e-12)
    assert np.all(render.face_normals[on_top, 2] > 0.999)  # all face up, none flipped
    extent = np.ptp(render.triangles[on_top], axis=1).max()
    assert extent < 0.008 < 0.02 < np.ptp(trimesh.Trimesh(solid.vertices, solid.faces).triangles, axis=1).max()
    k = Intrinsics(480, 360, 900, 900, 240, 180)
    client = pb.connect(pb.DIRECT)
    try:
        masks = []
        for path in (board_files(spec), board_visual_files(spec)):
            vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(path), physicsClientId=client)
            body = pb.createMultiBody(0, -1, vis, physicsClientId=client)
            seen = []
            for tilt, yaw in ((2.6, 0.3), (3.1, 1.2), (2.3, -0.7)):
                pos, quat = P.to_xyz_quat(P.make((0.0, 0.0, 0.3), P.rot_x(tilt) @ P.rot_z(yaw)))
                pb.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=client)
                _, _, rgba, _, seg = pb.getCameraImage(
                    k.width,
                    k.height,
                    viewMatrix=gl_view(np.eye(4)),
                    projectionMatrix=k.gl_projection(near=0.02, far=3.0),
                    renderer=pb.ER_TINY_RENDERER,
                    physicsClientId=client,
                )
                seen.append((np.asarray(seg) >= 0, np.asarray(rgba)[..., :3].astype(int)))
            pb.removeBody(body, physicsClientId=client)
            masks.append(seen)
        for (a, rgb_a), (b, rgb_b) in zip(*masks, strict=True):
            assert a.sum() > 10_000
            assert (a ^ b).sum() <= 0.002 * a.sum()
            both = a & b
            assert np.mean(np.abs(rgb_a[both] - rgb_b[both]).max(axis=1) > 40) < 0.01  # same shading
    finally:
        pb.disconnect(client)


def test_a_look_alike_is_unknown_when_most_of_its_face_is_hidden_or_tiny():
    """The angle rule, and also: less than half the face in view (another part in front) or a face of a
    few pixels makes a red or arrow button `unknown_button`."""
    from perception.camera import AZURE_KINECT_1280x720 as k
    from perception.visibility import face_mask, face_readable

    spec = RED_BUTTON
    facing = P.make((0.0, 0.0, 0.35), P.rot_x(np.pi))  # upright under a camera looking straight down
    everything = np.ones((k.height, k.width), bool)
    assert face_readable(facing, spec.face_centre, spec.head.radius, k, everything) == (True, "")
    face = face_mask(facing, spec.face_centre, spec.head.radius, k)
    cols = np.flatnonzero(face.any(axis=0))
    covered = everything.copy()
    covered[:, : cols[0] + int(0.6 * (cols[-1] - cols[0]))] = False  # a part in front of 60 % of it
    assert face_readable(facing, spec.face_centre, spec.head.radius, k, covered) == (False, "occluded")
    far = P.make((0.0, 0.0, 6.0), P.rot_x(np.pi))
    assert face_readable(far, spec.face_centre, spec.head.radius, k, everything) == (False, "small")
    away = P.make((0.0, 0.0, 0.35), P.rot_x(np.pi / 2 + 0.02))
    assert face_readable(away, spec.face_centre, spec.head.radius, k, everything) == (False, "angle")


def test_decoys_are_drawn_but_never_labelled(tmp_path, backgrounds, dataset):
    """The same seed with decoys added: the labelled parts keep their poses (decoys are placed after
    them), the decoys add pixels to the images, and no label names them."""
    plain, _ = dataset
    summary = generate(tmp_path, backgrounds, DatasetConfig(n=4, seed=4, decoys="m6x30_hex,m8x50_socket"))
    assert summary["config"]["decoys"] == "m6x30_hex,m8x50_socket"
    assert set(summary["labels"]) <= set(bop.OBJ_IDS) - {"m6x30_hex", "m8x50_socket"}
    changed = 0
    for split in ("train", "val", "test"):
        for scene in (tmp_path / split).glob("*"):
            _, gts, _ = bop.read_scene(scene)
            _, plain_gts, _ = bop.read_scene(plain / split / scene.name)
            for im, gt in gts.items():
                poses = sorted(np.round(g["cam_t_m2c"], 3).tolist() for g in gt)
                assert poses == sorted(np.round(g["cam_t_m2c"], 3).tolist() for g in plain_gts[im])
                a = cv2.imread(str(scene / "rgb" / f"{int(im):06d}.jpg")).astype(int)
                b = cv2.imread(str(plain / split / scene.name / "rgb" / f"{int(im):06d}.jpg")).astype(int)
                changed += int((np.abs(a - b).max(-1) > 60).sum() > 200)  # a decoy's worth of new pixels
    assert changed >= 3


def test_an_unknown_decoy_is_refused_in_one_line(tmp_path, capsys):
    code = main(
        ["dataset", "generate", "--capture", "3", "--n", "2", "--decoys", "m6x30_hex,spoon", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err
    assert code != 0 and "--decoys: unknown object 'spoon'" in err and "m6x30_hex" in err and len(err.splitlines()) == 1


def test_two_worker_processes_write_the_same_dataset_as_one(tmp_path, backgrounds, dataset):
    """Each image has its own seed, so the pool (the worker reaches it once, through fork) changes
    nothing but the speed."""
    plain, _ = dataset
    generate(tmp_path, backgrounds, DatasetConfig(n=10, seed=4), workers=2)
    for split in ("train", "val", "test"):
        for scene in (plain / split).glob("*"):
            assert (scene / "scene_gt.json").read_text() == (
                tmp_path / split / scene.name / "scene_gt.json"
            ).read_text()
            for jpg in (scene / "rgb").glob("*.jpg"):
                other = tmp_path / split / scene.name / "rgb" / jpg.name
                assert np.array_equal(cv2.imread(str(jpg)), cv2.imread(str(other)))


def test_slot_probability_loads_every_board_and_a_bad_one_is_refused(tmp_path, capsys):
    """`--slot-probability 1` seats every button (three buttons, five slots): the loaded boards the loop
    sees after its insertions; a value outside [0, 1] is refused in one line before any work."""
    out = tmp_path / "loaded"
    argv = ["dataset", "generate", "--capture", "2", "--n", "3", "--slot-probability", "1", "--out", str(out)]
    assert main(argv) == 0
    for scene in (out / s for s in ("train", "val", "test")):
        for folder in scene.glob("*/"):
            for im in json.loads((folder / "scene_semantic_gt.json").read_text()).values():
                assert sorted(b for b in im["slots"].values() if b) == sorted(BUTTONS), im
    assert json.loads((out / "dataset.json").read_text())["config"]["placement"]["slot_probability"] == 1.0
    capsys.readouterr()
    code = main(["dataset", "generate", "--capture", "2", "--n", "2", "--slot-probability", "1.5", "--out", str(out)])
    err = capsys.readouterr().err
    assert code != 0 and "--slot-probability 1.5" in err and "[0, 1]" in err and len(err.splitlines()) == 1
