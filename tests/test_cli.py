"""The README's commands run: `teachcell cell` writes a real camera image; errors are one line."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np

from app.cli import main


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
