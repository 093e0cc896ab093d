"""`teachcell perceive` on a photo from another camera: other intrinsics, lens distortion, a JPEG."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

pytest.importorskip("torch", reason="posenet extra not installed")

from app.cell import Cell  # noqa: E402
from app.cli import main  # noqa: E402
from app.scene import random_scene  # noqa: E402
from perception.camera import Intrinsics  # noqa: E402
from perception.photo import resample  # noqa: E402

PHOTO = Intrinsics(960, 540, 700.0, 702.0, 470.0, 276.0, (-0.12, 0.03, 0.001, -0.0005, 0.0))


def distorted_photo(cell) -> np.ndarray:
    """What a camera with PHOTO's lens sees: the cell renders through the lens of the intrinsics it is
    given (perception/lens.py)."""
    return cell.render(intrinsics=PHOTO).rgb


@pytest.fixture(scope="module")
def photo(tmp_path_factory):
    folder = tmp_path_factory.mktemp("photo")
    with Cell(random_scene(4, allow_side=False)) as cell:
        image = distorted_photo(cell)
        truth = {n: np.linalg.inv(cell.camera_pose) @ cell.pose(n) for n in cell.scene.object_names}
        marker = np.linalg.inv(cell.camera_pose) @ cell.marker_pose()
    cv2.imwrite(str(folder / "photo.jpg"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])
    calib = {"K": PHOTO.K.tolist(), "D": list(PHOTO.distortion), "width": PHOTO.width, "height": PHOTO.height}
    (folder / "calib.json").write_text(json.dumps(calib))
    return folder, truth, marker, image


def test_resampling_undoes_the_lens(photo):
    _, _, _, image = photo
    target = Intrinsics(1280, 720, 612.95, 612.92, 635.21, 367.68)
    out = resample(image, PHOTO, target)
    assert out.shape == (720, 1280, 3) and out.mean() > 50


def test_perceive_writes_detections_predicates_and_an_overlay(photo, capsys):
    folder, truth, marker, _ = photo
    out = folder / "out"
    code = main(["perceive", str(folder / "photo.jpg"), "--calibration", str(folder / "calib.json"), "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    data = json.loads((out / "detections.json").read_text())
    T = np.asarray(data["camera_to_table"])
    # the marker seen through the undistorted, resampled photo is where it truly is: within 1 % of its
    # distance (66 cm here; a 6 cm marker's depth is the least certain part of its pose)
    assert np.linalg.norm(T[:3, 3] - marker[:3, 3]) < 0.01 * np.linalg.norm(marker[:3, 3])
    assert np.degrees(np.arccos(np.clip((np.trace(T[:3, :3].T @ marker[:3, :3]) - 1) / 2, -1, 1))) < 1.5
    assert (out / "results.csv").read_text().startswith("scene_id,im_id,obj_id,score,R,t,time")
    assert "is_gripper_empty(gripper)" in json.loads((out / "predicates.json").read_text())["predicates"]
    assert cv2.imread(str(out / "overlay.png")).shape == (720, 1280, 3)
    boards = [d for d in data["detections"] if d["name"] in ("board2", "board3")]
    assert len(boards) == 2  # the shipped network finds both boards through another camera's lens
    for d in boards:  # the boards are the largest parts: each one found lies near its true place
        err = np.linalg.norm(np.asarray(d["pose_camera"])[:3, 3] - truth[d["name"]][:3, 3])
        assert err < 0.03, (d["name"], err)
    # the shipped net was trained on the cell's workspace: naming it is naming the default crop
    named = folder / "out_cell"
    argv = ["perceive", str(folder / "photo.jpg"), "--calibration", str(folder / "calib.json"), "--region", "cell"]
    assert main([*argv, "--out", str(named)]) == 0
    again = json.loads((named / "detections.json").read_text())["detections"]
    assert [d["name"] for d in again] == [d["name"] for d in data["detections"]]


def test_perceive_refuses_a_photo_without_marker_and_a_missing_calibration(photo, tmp_path, capsys):
    folder, _, _, image = photo
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full_like(image, 128))
    assert main(["perceive", str(blank), "--calibration", str(folder / "calib.json"), "--out", str(tmp_path)]) == 2
    assert "marker" in capsys.readouterr().err
    assert main(["perceive", str(blank), "--out", str(tmp_path)]) == 2
    assert "--calibration" in capsys.readouterr().err
    calib = str(folder / "calib.json")
    assert main(["perceive", str(blank), "--calibration", calib, "--region", "the table", "--out", str(tmp_path)]) == 2
    assert "--region 'the table'" in capsys.readouterr().err


def test_a_folder_of_photos_is_perceived_as_a_stream_each_as_it_would_be_alone(photo, tmp_path, capsys):
    """`teachcell perceive DIR` loads one network for the folder and streams the photos through it
    (the next one's network beside this one's table rules): each photo's detections are the ones it
    gets perceived alone, to a step of the edge alignment. A photo without its marker anywhere in the
    folder is refused by name before any photo is perceived."""
    folder, _, _, image = photo
    calib = str(folder / "calib.json")
    frames = tmp_path / "frames"
    frames.mkdir()
    with Cell(random_scene(6, allow_side=False)) as cell:
        other = distorted_photo(cell)
    for name, rgb in (("a.png", image), ("b.png", other), ("c.png", image[:, ::-1].copy())):
        cv2.imwrite(str(frames / name), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    # the mirrored photo's marker reads as no marker: a folder holding it is refused, naming it
    assert main(["perceive", str(frames), "--calibration", calib, "--out", str(tmp_path / "refused")]) == 2
    assert "c.png" in capsys.readouterr().err and not (tmp_path / "refused").exists()
    (frames / "c.png").unlink()
    cv2.imwrite(str(frames / "c.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    assert main(["perceive", str(frames), "--calibration", calib, "--out", str(tmp_path / "streamed")]) == 0
    for name in ("a", "b", "c"):
        alone = tmp_path / f"alone_{name}"
        assert main(["perceive", str(frames / f"{name}.png"), "--calibration", calib, "--out", str(alone)]) == 0
        want = json.loads((alone / "detections.json").read_text())["detections"]
        have = json.loads((tmp_path / "streamed" / name / "detections.json").read_text())["detections"]
        assert [(d["label"], d["name"]) for d in have] == [(d["label"], d["name"]) for d in want]
        assert np.allclose([d["score"] for d in have], [d["score"] for d in want], atol=5e-3)
        # the one network remembers where the fixed camera's markers were and looks there first, which
        # moves their corners, and so the table, by micrometres; through the edge alignment's grid (0.1
        # to 0.25 mm a step) that may move a part a step or two, and no more
        pairs = zip(have, want, strict=True)
        moved = [np.abs(np.subtract(h["pose_table"], w["pose_table"]))[:3, 3].max() for h, w in pairs]
        assert want and max(moved) < 5e-4, moved  # each photo shows parts, each where it is seen alone
    streamed = {n: json.loads((tmp_path / "streamed" / n / "detections.json").read_text()) for n in "ab"}
    assert streamed["a"]["detections"] != streamed["b"]["detections"]  # two scenes, two readings
