"""Every `teachcell ...` command in README.md runs, in the README's order, in one scratch folder.

The commands are read from the README itself, so a changed or added command is tested as written.
Only what makes them fit a test is changed, each by a rule below: image counts and capture poses
shrink, training stops after two batches, `teach` writes its domain into the scratch folder instead of
over the shipped one, and the files a user would bring (photos of the table, their calibration, a
photo, a mesh) are made first from the cell. `teach --gui` needs a display: it is parsed, and the
kinesthetic teaching it starts is driven headless in tests/test_kinesthetic.py.
"""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh

from app.cell import Cell
from app.cli import build_parser, main
from app.scene import SceneSpec, random_scene

ROOT = Path(__file__).resolve().parents[1]

SHRINK = [
    (r"--n \d+", "--n 6"),
    (r"--capture \d+", "--capture 3"),
    (r"--scenes \d+", "--scenes 2"),
    (r"--views \d+", "--views 1"),
    (r"--workers \d+", "--workers 1"),
    (r"--time-budget-min \d+", "--time-budget-min 5 --epochs 1 --steps-per-epoch 2 --batch 2"),
]


def readme_commands() -> list[str]:
    """Each `teachcell` command in the README's bash blocks (after `&&` too), comments stripped."""
    text = (ROOT / "README.md").read_text()
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            for part in line.split("&&"):
                part = part.strip()
                if part.startswith("teachcell "):
                    commands.append(part)
    return commands


def adapt(command: str, workspace: Path) -> list[str]:
    for pattern, replacement in SHRINK:
        command = re.sub(pattern, replacement, command)
    argv = shlex.split(command)[1:]
    if argv[0] == "teach":
        argv += ["--domain-dir", str(workspace / "domain")]
    return argv


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """A folder with what the README assumes a user has: demos, table photos with their calibration,
    a photo of a scene, and a mesh to add."""
    ws = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "demos", ws / "demos")
    shutil.copytree(ROOT / "domains" / "buttons", ws / "domain", ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    from perception.backgrounds import capture

    with Cell(SceneSpec(seed=0, placements=())) as cell:
        backgrounds, _ = capture(cell, 3, "near", seed=1)
    (ws / "photos").mkdir()
    for i, b in enumerate(backgrounds):
        cv2.imwrite(str(ws / "photos" / f"table_{i}.jpg"), cv2.cvtColor(b.image, cv2.COLOR_RGB2BGR))
    k = backgrounds[0].intrinsics
    fs = cv2.FileStorage(str(ws / "camera.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", k.K)
    fs.write("distortion_coefficients", np.zeros(5))
    fs.write("image_width", k.width)
    fs.write("image_height", k.height)
    fs.release()
    with Cell(random_scene(3, allow_side=False)) as cell:
        cv2.imwrite(str(ws / "photo.jpg"), cv2.cvtColor(cell.render().rgb, cv2.COLOR_RGB2BGR))
    trimesh.creation.box((60.0, 25.0, 12.0)).export(ws / "bracket.stl")
    mp = pytest.MonkeyPatch()
    mp.chdir(ws)
    mp.setenv("TEACHCELL_OBJECTS", str(ws / "objects"))
    yield ws
    mp.undo()


# What each command must leave behind (relative to the scratch folder), beyond its exit code.
PRODUCES = {
    "--tree-png out/tree.png": "out/tree.png",
    "--record out/episode": "out/episode/episode.json",
    "show out/episode": "out/episode/index.html",
    "add bracket": "objects/bracket/preview.png",
    "--out out/buttonpose": "out/buttonpose/preview.png",
    "--out out/real": "out/real/dataset.json",
    "--out out/screwdataset": "out/screwdataset/dataset.json",
    "--out out/with_bracket": "out/with_bracket/models/obj_000100.ply",
    "--out data/cell4k": "data/cell4k/dataset.json",
    "--out data/render4k": "data/render4k/preview.png",
    "--out runs/cell_lite ": "runs/cell_lite/model.pt",
    "--out runs/cell_lite_more": "runs/cell_lite_more/model.pt",
    "--out runs/cell_lite_14": "runs/cell_lite_14/model.pt",
    "--out runs/cell_lite/eval": "runs/cell_lite/eval/metrics.json",
    "--out runs/cell_lite/semantics": "runs/cell_lite/semantics/semantics.json",
    "perceive photo.jpg": "perceived/overlay.png",
    "perceive photos/": "perceived_photos/table_0/overlay.png",
}

COMMANDS = readme_commands()


def test_the_readme_has_the_commands_this_file_expects():
    assert len(COMMANDS) >= 15
    for key in PRODUCES:
        assert any(key.strip() in c for c in COMMANDS), f"no README command contains {key!r}"


@pytest.mark.parametrize("index", range(len(COMMANDS)), ids=[c[:60] for c in COMMANDS])
def test_readme_command_runs(index, workspace, capsys):
    command = COMMANDS[index]
    argv = adapt(command, workspace)
    if "--gui" in argv:
        args = build_parser().parse_args(argv)
        assert args.gui and args.func.__name__ == "cmd_teach"
        return
    code = main(argv)
    out = capsys.readouterr().out
    learned = "--perception posenet" in command or "perception: posenet" in out
    if argv[0] == "solve" and learned:
        # a learned-perception episode may fail; it must still end in a judged result, never an error
        assert code in (0, 1) and "result: " in out, out[-3000:]
    else:
        assert code == 0, out[-3000:]
    for key, path in PRODUCES.items():
        if key in command + " ":
            assert (workspace / path).exists(), f"{command!r} did not write {path}"
