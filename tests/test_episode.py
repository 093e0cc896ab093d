"""`solve --record DIR` then `show DIR`: the files an episode leaves, and the page a browser opens."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from app.cli import main
from app.scene import parse_scene
from skills.backend import read_record

SCENE = {
    "seed": 7,
    "objects": {
        "board2": {"xy": [0.46, -0.16], "yaw": 0.2},
        "board3": {"xy": [0.44, 0.13], "yaw": -0.35},
        "red_button": {"xy": [0.36, -0.01], "yaw": 0.4},
        "arrow_button": {"xy": [0.56, 0.03]},
        "safety_button": {"xy": [0.33, 0.25]},
    },
}


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("episode")
    (tmp / "scene.yaml").write_text(parse_scene(SCENE).to_yaml())
    folder = tmp / "ep"
    goal = "is_button_in_slot(red_button, board3_slot2)"
    args = ["solve", "--scene", str(tmp / "scene.yaml"), "--goal", goal, "--perception", "oracle"]
    code = main([*args, "--record", str(folder)])
    assert code == 0
    return folder


def test_recorded_episode_holds_every_picture_and_the_command_stream(episode):
    files = json.loads((episode / "episode.json").read_text())
    report = json.loads((episode / files["report"]).read_text())
    assert report["success"] and len(files["perceptions"]) == report["perceptions"] >= 3
    first = Image.open(episode / files["perceptions"][0]["image"])
    assert first.size[0] > 1280  # the camera image plus the predicate panel
    assert "is_slot_empty(board3_slot2)" in files["perceptions"][0]["predicates"]
    assert "is_button_in_slot(red_button, board3_slot2)" in files["perceptions"][-1]["predicates"]
    # the drawn overlay differs from the bare camera image where the boxes and axes are
    pixels = np.asarray(first)[:, :1280].astype(int)
    assert (np.abs(np.diff(pixels, axis=1)) > 0).mean() > 0.01
    gif = Image.open(episode / files["video"])
    assert gif.n_frames >= 20
    assert files["trees"] == ["tree_1.png"] and Image.open(episode / "tree_1.png").size[0] > 200
    assert Image.open(episode / files["plans"]).size[0] > 200
    rows, meta = read_record(episode / "robot")
    assert meta["samples"] == len(rows) > 1000 and np.all(np.diff(rows[:, 0]) > 0)
    assert [e["gripper"] for e in meta["gripper_events"]] == ["close", "open"]  # pick, then insert
    # the stream stays inside the limits it declares
    dt = meta["control_period_s"]
    assert np.all(np.abs(rows[:, 7:13]) <= np.array(meta["limits"]["velocity_rad_s"]) * 1.02)
    assert np.all(np.abs(np.diff(rows[:, 7:13], axis=0) / dt) <= np.array(meta["limits"]["acceleration_rad_s2"]) * 1.02)


def test_show_page_loads_every_image_in_headless_chromium(episode, tmp_path, capsys):
    assert main(["show", str(episode)]) == 0
    page = episode / "index.html"
    text = page.read_text()
    assert "success" in text and "tree_1.png" in text and "episode.gif" in text
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium is not installed (CI installs it; apt-get install chromium)")
    out = subprocess.run(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--allow-file-access-from-files",
            "--virtual-time-budget=10000",
            "--dump-dom",
            page.resolve().as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout
    found = re.search(r'data-images="(\d+)" data-broken="(\d+)"', out)
    assert found, out[-2000:]
    images, broken = map(int, found.groups())
    n_expected = len(json.loads((episode / "episode.json").read_text())["perceptions"]) + 3  # + gif, plans, tree
    assert images == n_expected and broken == 0


def test_show_refuses_a_folder_without_an_episode(tmp_path, capsys):
    assert main(["show", str(tmp_path)]) == 2
    assert "no episode.json" in capsys.readouterr().out
