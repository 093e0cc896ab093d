"""The README's commands run: `teachcell cell` writes a real camera image; errors are one line."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np

from app.cli import main
from app.scene import load_scene


def test_cell_snapshot_writes_the_camera_image(tmp_path, capsys):
    out = tmp_path / "out" / "cell.png"
    assert main(["cell", "--seed", "0", "--snapshot", str(out), "--save-scene", str(tmp_path / "s.yaml")]) == 0
    img = cv2.imread(str(out))
    assert img.shape == (720, 1280, 3)
    assert img.std() > 20  # a scene, not a blank frame
    assert "red_button" in capsys.readouterr().out
    # the saved scene (rounded to micrometres) rebuilds the same image up to a few edge pixels
    again = tmp_path / "again.png"
    assert main(["cell", "--scene", str(tmp_path / "s.yaml"), "--snapshot", str(again)]) == 0
    diff = np.abs(cv2.imread(str(again)).astype(int) - img.astype(int)).max(axis=2)
    assert (diff > 30).mean() < 0.002


def test_bad_scene_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects:\n  purple_button: {xy: [0.4, 0]}\n")
    assert main(["cell", "--scene", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("teachcell: error:") and "unknown object" in err and "\n" not in err


def test_python_dash_m_app_is_the_same_program():
    r = subprocess.run([sys.executable, "-m", "app", "--help"], capture_output=True, text=True, check=True)
    assert "cell" in r.stdout


def test_teach_command_writes_a_domain(tmp_path, capsys):
    code = main(
        [
            "teach",
            "--demo",
            "demos/pick_insert_small.yaml",
            "--fresh",
            "--domain-dir",
            str(tmp_path),
            "--record-dir",
            str(tmp_path / "rec"),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "pick_small(?smallbutton - SmallButton, ?gripper - Gripper)" in out
    assert "(:action insert_small" in (tmp_path / "domain.pddl").read_text()
    assert (tmp_path / "rec" / "pick_insert_small.recording.yaml").exists()


def test_dataset_generate_command(tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["dataset", "generate", "--capture", "3", "--n", "3", "--out", str(out), "--seed", "2"]) == 0
    assert "backgrounds: 3 usable" in capsys.readouterr().out
    assert (out / "camera.json").exists() and (out / "preview.png").exists()
    assert len(list(out.glob("*/*/rgb/*.jpg"))) == 3


def test_cell_sensor_snapshot_is_a_noisy_frame_and_its_saved_scene_keeps_the_sensor(tmp_path):
    ideal, real = tmp_path / "ideal.png", tmp_path / "sensor.png"
    assert main(["cell", "--seed", "0", "--snapshot", str(ideal)]) == 0
    assert (
        main(["cell", "--seed", "0", "--sensor", "--snapshot", str(real), "--save-scene", str(tmp_path / "s.yaml")])
        == 0
    )
    a = cv2.imread(str(ideal), cv2.IMREAD_GRAYSCALE).astype(float)
    b = cv2.imread(str(real), cv2.IMREAD_GRAYSCALE).astype(float)
    # where the ideal frame is flat (8x8 blocks of one grey level) the sensor's shows its noise: sigma 2
    # grey levels a channel, 1.34 once the channels are mixed to grey (0.299, 0.587, 0.114)
    blocks = a[: a.shape[0] // 8 * 8, : a.shape[1] // 8 * 8].reshape(a.shape[0] // 8, 8, -1, 8)
    flat = blocks.std(axis=(1, 3)) < 0.3
    noisy = b[: b.shape[0] // 8 * 8, : b.shape[1] // 8 * 8].reshape(b.shape[0] // 8, 8, -1, 8).std(axis=(1, 3))
    assert flat.sum() > 100 and 1.0 < float(np.median(noisy[flat])) < 1.7
    spec = load_scene(tmp_path / "s.yaml")
    assert spec.camera.noise_sigma == 2.0 and any(spec.camera.intrinsics.distortion)


def test_a_calibration_error_on_the_oracle_is_refused_in_one_line(capsys):
    goal = "is_button_in_slot(red_button, board3_slot1)"
    assert main(["solve", "--perception", "oracle", "--goal", goal, "--calibration-error", "2", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--calibration-error" in err and "use --perception posenet" in err and "\n" not in err


def test_solve_on_posenet_told_a_marker_5_mm_off_reads_the_table_5_mm_off_and_still_inserts(tmp_path, capsys):
    report = tmp_path / "r.json"
    goal = "is_button_in_slot(red_button, board3_slot1)"
    argv = ["solve", "--perception", "posenet", "--seed", "0", "--goal", goal, "--calibration-error", "5", "0"]
    assert main([*argv, "--report", str(report)]) == 0
    assert "told 5 mm and 0 deg off" in capsys.readouterr().out
    r = json.loads(report.read_text())
    # the marker is seen where it is; what the robot places through it is the calibration's 5 mm off
    assert r["table_error"]["marker_mm"] < 1.0 and 4.0 < r["table_error"]["at_table_centre_mm"] < 6.0
    assert r["goals_in_truth"] == {goal: True}
