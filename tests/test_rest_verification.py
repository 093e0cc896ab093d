"""How a button rests, told from the image when the network's tilt cannot: edge verification of every
resting hypothesis, and a look-alike whose face the camera cannot see named `unknown_button`."""

from __future__ import annotations

import numpy as np
import pytest

from app.cell import Cell
from app.scene import Placement, SceneSpec
from domains import pose as P
from domains.buttons.catalogue import BUTTONS
from perception.faces import MIN_BODY_SHARE, body_share
from perception.posenet.data import hull_box
from perception.posenet.resting import _face_at, by_the_face, prior_poses, read_faces, rest_choice, support_prior
from perception.refine import EdgeAligner, body_outline
from perception.visibility import face_visible
from tests.views import table_view

SPOTS = {"red_button": (0.40, 0.10), "arrow_button": (0.48, -0.12), "safety_button": (0.52, 0.08)}


def _towards_camera(cell, xy) -> float:
    camera = cell.camera_pose[:3, 3]
    return float(np.arctan2(camera[1] - xy[1], camera[0] - xy[0]))


@pytest.fixture(scope="module")
def scene():
    """Red lying with its face turned from the camera, arrow lying with its face towards it, safety
    standing: the tilt rule stands all three up. The lying ones lie across the line of sight (57 deg
    off it): one lying straight along it shows nearly the outline of a standing one, and the image
    cannot tell them apart (measured: 1.80 px standing vs 2.03 lying for the true lying pose)."""
    with Cell(SceneSpec(seed=0, placements=())) as probe:
        away = _towards_camera(probe, SPOTS["red_button"]) + np.pi - 1.0
        towards = _towards_camera(probe, SPOTS["arrow_button"]) + 1.0
    placements = (
        Placement("red_button", SPOTS["red_button"], away, "side"),
        Placement("arrow_button", SPOTS["arrow_button"], towards, "side"),
        Placement("safety_button", SPOTS["safety_button"], 0.3, "upright"),
    )
    return table_view(placements)


def _network_like(truth: np.ndarray, k: int) -> np.ndarray:
    """What this network gives for any button: the centre a few mm off, standing, any yaw."""
    return P.make(truth[:3, 3] + [0.003 * (-1) ** k, 0.002, 0.004], P.rot_z(0.7 * k))


def test_edges_lay_down_the_lying_buttons_the_tilt_rule_stands_up(scene):
    image, K, T_cam_table, truth = scene
    names = list(SPOTS)
    guesses = [_network_like(truth[n], k) for k, n in enumerate(names)]
    # the network's 2D box, as it was trained: the projected hull of the true pose
    boxes = [hull_box(n, T_cam_table @ truth[n], K) for n in names]
    T_table_cam = np.linalg.inv(T_cam_table)
    _, rule_only = prior_poses(names, [0.9] * 3, guesses, T_table_cam)
    assert all(T[2, 2] > 0.99 for T in rule_only)  # without the image every one is stood up
    aligner = EdgeAligner(image, K, T_cam_table)
    _, found = prior_poses(names, [0.9] * 3, guesses, T_table_cam, aligner=aligner, boxes=boxes)
    for name, T in zip(names, found, strict=True):
        true_tilt, tilt = (np.degrees(np.arccos(np.clip(X[2, 2], -1, 1))) for X in (truth[name], T))
        assert abs(tilt - true_tilt) < 3.0, (name, tilt, true_tilt)
        assert np.linalg.norm(T[:3, 3] - truth[name][:3, 3]) < 0.003, name
        seen = [face_visible(T_cam_table @ X, BUTTONS[name].face_centre) for X in (truth[name], T)]
        assert seen[0] == seen[1], name  # the lying ones turned head to the right end
    verified = [e for e in aligner.log if "rests_px" in e]
    assert {e["label"]: e["chosen"] for e in verified} == {
        "red_button": "side",
        "arrow_button": "side",
        "safety_button": "upright",
    }
    # the look-alike whose face is turned away cannot have been read: unknown, whatever the class head said
    labels, _ = read_faces(names, found, T_cam_table)
    assert labels == ["unknown_button", "arrow_button", "safety_button"]
    assert read_faces(names, found, T_cam_table, skip=(0,))[0][0] == "red_button"  # a held part keeps its name


def test_the_rule_stands_unless_a_hypothesis_wins_by_the_margin():
    costs = {"upright": 2.0, "side": 1.5}
    assert rest_choice(costs, None, "upright", margin_px=0.65) == "upright"
    assert rest_choice(costs, None, "upright", margin_px=0.4) == "side"
    # a box that the lying hull fills far better tips it
    assert rest_choice(costs, {"upright": 0.3, "side": 0.7}, "upright", margin_px=0.65) == "side"


def test_a_lying_body_shows_its_stem_and_a_standing_one_its_face_rim():
    camera = np.array([0.0, 0.0, 0.7])
    standing = body_outline("red_button", P.make((0.0, 0.0, 0.016)), camera)
    face_z = BUTTONS["red_button"].height / 2
    assert np.sum(np.isclose(standing[:, 2], face_z)) == 32  # the whole face rim, seen from above
    lying = body_outline("red_button", P.make((0.1, 0.0, 0.014), P.rot_x(np.pi / 2)), camera)
    stem = BUTTONS["red_button"].stem
    assert np.any(np.isclose(np.hypot(lying[:, 0], lying[:, 1]), stem.radius) & (lying[:, 2] < stem.z))


def test_a_look_alike_is_turned_end_for_end_and_laid_down_by_its_face(scene):
    """The edges' hypotheses are handed over wrong, as the black face on the dark body leaves them now
    and then: the arrow (face to the camera) turned end for end, the red (face away) stood up. The face
    puts both right: a design where the arrow's face turns to the camera, none where the standing red
    would show its face."""
    image, K, T_cam_table, truth = scene
    aligner = EdgeAligner(image, K, T_cam_table)
    T_table_cam = np.linalg.inv(T_cam_table)
    upright = next(r for r in BUTTONS["red_button"].resting_poses if r.name == "upright")
    face = BUTTONS["arrow_button"].face_centre

    arrow = truth["arrow_button"]
    end_over = arrow.copy()
    end_over[:3, :3] = P.rot_z(np.pi)[:3, :3] @ arrow[:3, :3]
    standing = support_prior("arrow_button", arrow, T_table_cam, rest=upright)
    fits = {
        "side": aligner.fit("arrow_button", "side", end_over, whole_turn=False),
        "upright": aligner.fit("arrow_button", "upright", standing),
    }
    assert not face_visible(T_cam_table @ fits["side"][0], face)  # handed over with its face away
    name, (pose, _) = by_the_face(aligner, "arrow_button", fits, "side")
    assert name == "side" and face_visible(T_cam_table @ pose, face)
    assert np.linalg.norm(pose[:3, 3] - arrow[:3, 3]) < 0.003

    red = truth["red_button"]
    fits = {
        "upright": aligner.fit("red_button", "upright", support_prior("red_button", red, T_table_cam, rest=upright)),
        "side": aligner.fit("red_button", "side", red, whole_turn=False),
    }
    name, (pose, _) = by_the_face(aligner, "red_button", fits, "upright")
    assert name == "side" and not face_visible(T_cam_table @ pose, face)
    assert np.linalg.norm(pose[:3, 3] - red[:3, 3]) < 0.003


@pytest.mark.parametrize("cost, expected", [(4.0, "side"), (1.5, "seated")])
def test_a_design_seen_overrules_the_edges_only_from_a_hypothesis_that_fits_them(scene, cost, expected):
    """The edges' choice lies with its face turned away (the red, fitted at 1 px); another hypothesis
    puts its face on a design (here the arrow's face, which it reads), but fits the edges `cost` px.
    Where it fits far worse than FACE_SHOW_MARGIN_PX allows, it is a face seen through a wrong pose
    (fresh near AR set, seed 23: a lying button stood up at 4.2 px against 1.6, where the standing
    pose's face fell on its own red face at a grazing angle); within it, the design wins."""
    image, K, T_cam_table, truth = scene
    aligner = EdgeAligner(image, K, T_cam_table)
    fits = {"side": (truth["red_button"], 1.0), "seated": (truth["arrow_button"], cost)}
    name, (pose, _) = by_the_face(aligner, "red_button", fits, "side")
    assert name == expected
    assert pose is fits[expected][0]


def _heading_apart(a: np.ndarray, b: np.ndarray) -> float:
    """How far apart two lying buttons' axes point, seen from above (radians)."""
    turn = np.arctan2(a[1, 2], a[0, 2]) - np.arctan2(b[1, 2], b[0, 2])
    return float(abs(np.angle(np.exp(1j * turn))))


@pytest.mark.parametrize(
    "turn, off, face_to_camera",
    [(-np.pi / 2, (0.0, 0.0), True), (-np.pi / 2, (0.004, 0.003), True), (np.pi / 2, (0.0, 0.0), False)],
)
def test_a_lying_look_alike_fitted_at_a_wrong_turn_is_found_by_its_face(scene, turn, off, face_to_camera):
    """The lying search handed over settled a quarter turn off (as the fresh near AR set's seed 23 showed
    seven times, 80-110 degrees off and 5-10 mm away): where the arrow's face is turned to the camera
    there but shows no design, and no other hypothesis shows one, its next-best turns are refined and
    read (`EdgeAligner.lying_alternatives`), and the one whose face shows the design is taken. Where the
    fit turns the face away, nothing says it is wrong (the network's naming the design did not: asked
    there too, the fresh near sets lost hidden-faced look-alikes), and it stands."""
    image, K, T_cam_table, truth = scene
    aligner = EdgeAligner(image, K, T_cam_table)
    arrow = truth["arrow_button"]
    wrong = arrow.copy()
    wrong[:3, :3] = P.rot_z(turn)[:3, :3] @ arrow[:3, :3]
    wrong[:2, 3] += off
    handed = aligner.fit("arrow_button", "side", wrong, whole_turn=False)
    reading = _face_at(aligner, handed[0])
    assert (reading is not None) == face_to_camera and not (reading and reading.shows_a_design())
    assert _heading_apart(handed[0], arrow) > np.radians(45)
    upright = next(r for r in BUTTONS["arrow_button"].resting_poses if r.name == "upright")
    standing = support_prior("arrow_button", arrow, np.linalg.inv(T_cam_table), rest=upright)
    fits = {"side": handed, "upright": aligner.fit("arrow_button", "upright", standing)}
    name, (pose, cost) = by_the_face(aligner, "arrow_button", fits, "side")
    if not face_to_camera:
        assert name == "side" and pose is handed[0]
        return
    assert name == "side" and np.linalg.norm(pose[:3, 3] - arrow[:3, 3]) < 0.001
    assert _heading_apart(pose, arrow) < np.radians(5)
    assert _face_at(aligner, pose).shows_a_design() and cost < handed[1]


def test_a_lying_look_alike_whose_face_is_away_is_found_where_every_fit_shows_a_blank_face(scene):
    """A look-alike lying with its face turned from the camera shows its stem's dark end, and the
    whole-turn search can fit it as a face-on button well off (fresh near AR sets: stood up 4-6 mm off,
    or lying end for end 17-22 mm off, while the prior's start lay 1-8 mm from the truth). Every
    hypothesis then puts the face on the dark body, no design shows, and the reading was dropped as no
    part. Searched again over the turns that hide the face, from the prior's start, the lying fit is
    found: face away, so `unknown_button` for the face rules, not a part lost."""
    image, K, T_cam_table, truth = scene
    aligner = EdgeAligner(image, K, T_cam_table)
    red = truth["red_button"]
    face = BUTTONS["red_button"].face_centre
    end_over = red.copy()  # lying end for end, 10 mm back along its axis: its face on the stem's end
    end_over[:3, :3] = P.rot_z(np.pi)[:3, :3] @ red[:3, :3]
    end_over[:2, 3] -= 0.010 * end_over[:2, 2] / np.linalg.norm(end_over[:2, 2])
    handed = aligner.fit("red_button", "side", end_over, whole_turn=False)
    upright = next(r for r in BUTTONS["red_button"].resting_poses if r.name == "upright")
    T_table_cam = np.linalg.inv(T_cam_table)
    standing = aligner.fit("red_button", "upright", support_prior("red_button", red, T_table_cam, rest=upright))
    for pose, _ in (handed, standing):  # every fit turns the face to the camera and shows no design
        reading = _face_at(aligner, pose)
        assert reading is not None and not reading.shows_a_design()
    start = red.copy()
    start[:2, 3] += (0.004, -0.003)  # the prior's start: the network's centre on the table, a few mm off
    fits = {"side": handed, "upright": standing}
    name, (pose, _) = by_the_face(aligner, "red_button", fits, "side", {"side": start})
    assert name == "side" and not face_visible(T_cam_table @ pose, face)
    assert np.linalg.norm(pose[:3, 3] - red[:3, 3]) < 0.002
    labels, _ = read_faces(["red_button"], [pose], T_cam_table, image=image, K=K)
    assert labels == ["unknown_button"]


def test_the_body_share_tells_a_look_alike_body_from_a_coloured_part_of_its_size(scene):
    """The red button lying with its face turned away shows its dark grey body over most of its
    silhouette; the same silhouette repainted the blue of the untrained cap, or moved onto the bare
    table, does not: what keeps a cap fitted as a face-away button from being handed over."""
    import cv2

    image, K, T_cam_table, truth = scene
    T = T_cam_table @ truth["red_button"]
    assert not face_visible(T, BUTTONS["red_button"].face_centre)
    assert body_share(image, K, T, "red_button") >= 0.9
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    hsv[..., 0], hsv[..., 1] = 110, 205  # OpenCV hue of the cap's blue; its saturation, as rendered
    hsv[..., 2] = np.maximum(hsv[..., 2], 120)
    assert body_share(cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB), K, T, "red_button") < 0.1
    beside = T.copy()
    beside[:3, 3] += T_cam_table[:3, :3] @ np.array([0.0, 0.06, 0.0])  # 6 cm along the table: no part there
    assert body_share(image, K, beside, "red_button") < MIN_BODY_SHARE
