"""Reading a look-alike's face: the design on it names red from arrow, and the arrow's turn."""

from __future__ import annotations

import numpy as np
import pytest

from app.cell import Cell
from app.scene import Placement, SceneSpec
from domains import pose as P
from domains.buttons.catalogue import LOOK_ALIKES
from perception.faces import read_face
from perception.metrics import add
from perception.posenet.resting import _one_look_alike_each, read_faces


@pytest.fixture(scope="module")
def faces():
    placements = (
        Placement("red_button", (0.40, 0.10), 0.3, "upright"),
        Placement("arrow_button", (0.48, -0.12), 2.0, "upright"),
    )
    with Cell(SceneSpec(seed=0, placements=placements)) as cell:
        k = cell.scene.camera.intrinsics
        T_cam_table = np.linalg.inv(cell.camera_pose) @ cell.marker_pose()
        to_table = np.linalg.inv(cell.marker_pose())
        yield cell.render().rgb, k.K, T_cam_table, {n: to_table @ cell.pose(n) for n in LOOK_ALIKES}


@pytest.mark.parametrize("off", [0.9, -2.2])
def test_the_design_names_the_button_and_the_arrow_gives_its_turn(faces, off):
    """From a pose right but for its turn about the button's axis (what edges and the prior leave)."""
    image, K, T_cam_table, truth = faces
    for name in LOOK_ALIKES:
        unturned = T_cam_table @ truth[name] @ P.make(rotation=P.rot_z(-off))
        reading = read_face(image, K, unturned, LOOK_ALIKES)
        assert reading.design == name and reading.confident(), reading
        if name == "arrow_button":
            error = (reading.turn - off + np.pi) % (2 * np.pi) - np.pi
            assert abs(np.degrees(error)) <= 5.0, np.degrees(error)  # the 72-sample grid: 5 degrees


def test_the_plugin_acts_on_the_face_not_on_a_wrong_class_head(faces):
    """The network swapped the two and has no heading for the arrow: the faces put both right, and the
    arrow's ADD (its asymmetric design counted) falls from centimetres to about a millimetre."""
    image, K, T_cam_table, truth = faces
    swapped = ["arrow_button", "red_button"]  # at the red's pose, then at the arrow's
    guesses = [truth[n] @ P.make(rotation=P.rot_z(1.3)) for n in LOOK_ALIKES]
    labels, poses = read_faces(swapped, guesses, T_cam_table, image=image, K=K)
    assert labels == list(LOOK_ALIKES)
    points = np.random.default_rng(0).uniform(-0.014, 0.014, (300, 3))
    before, after = (
        add(points, T[:3, :3], T[:3, 3], truth["arrow_button"][:3, :3], truth["arrow_button"][:3, 3])
        for T in (guesses[1], poses[1])
    )
    assert before > 0.01 and after < 0.002, (before, after)
    # without the image the network's labels stand (nothing to read the face from)
    assert read_faces(swapped, guesses, T_cam_table)[0] == swapped


def _face_column(K, T_cam_obj) -> float:
    """The image column of a face's centre."""
    from domains.buttons.catalogue import BUTTONS

    c = T_cam_obj[:3, :3] @ BUTTONS["red_button"].face_centre + T_cam_obj[:3, 3]
    return float(K[0, 0] * c[0] / c[2] + K[0, 2])


@pytest.mark.parametrize("kept", [0.7, 0.3])
def test_a_face_the_image_edge_cuts_is_read_from_the_part_inside(faces, kept):
    """The image cut through each face, `kept` of its width left: 70 % names the design (it was left
    unread), 30 % is too little to read."""
    image, K, T_cam_table, truth = faces
    for name in LOOK_ALIKES:
        T = T_cam_table @ truth[name]
        radius_px = K[0, 0] * 0.014 / T[2, 3]  # the head's radius, about, at its depth
        cut = int(round(_face_column(K, T) + radius_px * (2 * kept - 1)))
        reading = read_face(np.ascontiguousarray(image[:, :cut]), K, T, LOOK_ALIKES)
        if kept > 0.5:
            assert reading is not None and reading.design == name and reading.confident(), reading
        else:
            assert reading is None


def test_a_reading_whose_face_shows_no_design_is_not_a_part(cap):
    """A blue cap lying on its side, read as a standing red button (bench/solve.py beside the
    look-alikes: it outscored the real red button in 3 of 40 first looks): where that pose puts the
    face the image shows no design, so nothing is there to act on; the real red button beside it keeps
    its name."""
    from domains import user_objects
    from tests.views import table_view

    rest = max(user_objects.load(cap).resting_poses, key=lambda r: r.probability).name
    placed = (Placement("red_button", (0.40, 0.10), 0.3, "upright"),)
    image, K, T_cam_table, truth = table_view(placed, clutter=(Placement(cap, (0.42, -0.06), 0.8, rest),))
    at_cap = truth["red_button"].copy()
    at_cap[:2, 3] = truth[cap][:2, 3]  # standing where the cap lies, the head at a red button's height
    labels, _ = read_faces(["red_button", "red_button"], [at_cap, truth["red_button"]], T_cam_table, image=image, K=K)
    assert labels == [None, "red_button"]


def test_a_face_that_confirms_a_name_holds_it_against_the_unconfirmed_readings_of_it():
    """The cell holds one red button: a face read as red settles where it is, and the other red
    readings, whose faces said nothing sure, are dropped, near it or apart; a reading left out (held,
    or under the acting score), and a name no face confirmed, keep theirs."""
    labels = ["red_button", "red_button", "red_button", "red_button", "arrow_button"]
    assert _one_look_alike_each(labels, confirmed=[0], skip=(3,)) == [
        "red_button",
        None,
        None,
        "red_button",
        "arrow_button",
    ]
    assert _one_look_alike_each(labels, confirmed=[]) == labels
    assert _one_look_alike_each(labels, confirmed=[4]) == labels


def test_beside_the_look_alikes_the_real_red_is_handed_over_not_the_cap(tmp_path, monkeypatch):
    """bench/solve.py --clutter lookalikes, three seed 66, the shipped net: the blue cap, lying, read as
    a red button at 0.879 and the real red at 0.868; the cap's face at its aligned pose read unsure,
    the red's red beyond doubt. The plugin hands over the real red (within 5 mm) and names nothing
    red at the cap, so the goal is planned on what is there."""
    from app.executor import observe
    from bench.decoys import lookalike_objects
    from bench.solve import make_task
    from perception.posenet.plugin import PosenetPerception, default_checkpoint

    monkeypatch.setenv("TEACHCELL_OBJECTS", str((tmp_path / "objects").resolve()))
    clutter = tuple(lookalike_objects(tmp_path / "objects").split(","))
    scene, _ = make_task("three", 66, clutter)
    with Cell(scene) as cell:
        found = {d.name: d.pose for d in PosenetPerception(default_checkpoint()).perceive(observe(cell))}
        red, cap = cell.pose("red_button"), cell.pose("cap_blue")
    assert "red_button" in found, sorted(n for n in found if n)
    assert np.linalg.norm(found["red_button"][:3, 3] - red[:3, 3]) < 0.005
    assert np.linalg.norm(found["red_button"][:3, 3] - cap[:3, 3]) > 0.1
