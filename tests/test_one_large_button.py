"""The cell holds one safety button: a second strong safety reading apart from a stronger one is a
look-alike (a red button cut by the image's edge reads as a safety button, and the size test renames a
cut part only by a wide margin), placed as `unknown_button` where it stands, for its face to name. A
second reading over the same safety button, a held one, or one without the inventory keeps its name; of
two readings of the one head, the stronger takes the pose that fits the image better; and of two readings
apart, one on a yellow puck the size of the safety head, the one that fits the image as a standing safety
button holds the name, whichever the network scored higher."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import Placement
from domains import pose as P
from domains.buttons.catalogue import UNKNOWN_BUTTON
from perception.posenet.resting import _one_large_button, prior_poses
from perception.refine import EdgeAligner
from tests.views import table_view

PLACED = (
    Placement("red_button", (0.40, 0.10), 0.3, "upright"),
    Placement("safety_button", (0.46, -0.10), -0.5, "upright"),
)
INVENTORY = ("board2", "board3", "red_button", "arrow_button", "safety_button")


@pytest.fixture(scope="module")
def scene():
    return table_view(PLACED)


def _read(truth: np.ndarray) -> np.ndarray:
    """The network's pose: a mm or two off and a few degrees tilted (table frame)."""
    return P.make((0.001, -0.001, 0.002)) @ truth @ P.make(rotation=P.rot_x(np.radians(4)))


def _prior(scene, poses, scores, inventory=INVENTORY, skip=()):
    image, K, T_cam_table, _ = scene
    aligner = EdgeAligner(image, K, T_cam_table)
    labels = ["safety_button"] * len(poses)
    return prior_poses(labels, scores, poses, np.linalg.inv(T_cam_table), None, skip, aligner, None, inventory)


def test_a_second_safety_reading_apart_is_the_look_alike_where_it_stands(scene):
    truth = scene[3]
    labels, poses = _prior(scene, [_read(truth["safety_button"]), _read(truth["red_button"])], [0.95, 0.6])
    assert labels == ["safety_button", UNKNOWN_BUTTON]
    for pose, name in zip(poses, ("safety_button", "red_button"), strict=True):
        shift, _ = P.error(pose, truth[name])
        assert shift < 0.002, (name, shift)


@pytest.mark.parametrize(
    "case",
    ["no inventory", "same button twice", "the stronger one held"],
)
def test_a_second_safety_reading_is_left_where_the_rule_does_not_hold(scene, case):
    truth = scene[3]
    safety, red = _read(truth["safety_button"]), _read(truth["red_button"])
    twice = P.make((0.008, 0.004, 0.0)) @ safety  # 9 mm off the first: the same head read again
    args = {
        "no inventory": ([safety, red], [0.95, 0.6], None, ()),
        "same button twice": ([safety, twice], [0.95, 0.6], INVENTORY, ()),
        "the stronger one held": ([safety, red], [0.95, 0.6], INVENTORY, (0,)),
    }[case]
    labels, _ = _prior(scene, args[0], args[1], args[2], args[3])
    assert labels == ["safety_button", "safety_button"]


def _same_head(scene, off_m: float):
    """Two placed readings of the one safety head (table frame): the stronger `off_m` along x from the
    truth, the weaker on it; through the rule alone, as `prior_poses` calls it after placing them."""
    image, K, T_cam_table, truth = scene
    aligner = EdgeAligner(image, K, T_cam_table)
    labels, scores = ["safety_button", "safety_button"], [0.93, 0.89]
    out = [P.make((off_m, 0.0, 0.0)) @ truth["safety_button"], truth["safety_button"].copy()]

    def place(name, i):
        raise AssertionError("a reading of the same head was renamed")

    _one_large_button(labels, scores, out, (), INVENTORY, place, aligner)
    return labels, out, truth["safety_button"]


def test_of_two_readings_of_the_one_head_the_stronger_takes_the_pose_that_fits(scene):
    labels, out, truth = _same_head(scene, 0.006)  # 6 mm off: past the 4.6 mm ADD-S bar
    assert labels == ["safety_button", "safety_button"]
    assert P.error(out[0], truth)[0] < 1e-6  # the strongest now holds the truth's pose
    assert P.error(out[1], truth)[0] > 0.005


def test_readings_of_the_one_head_that_fit_alike_keep_their_poses(scene):
    labels, out, truth = _same_head(scene, 0.0003)  # 0.3 mm: neither fits better by the margin
    assert P.error(out[0], truth)[0] > 0.0002
    assert P.error(out[1], truth)[0] < 1e-6


@pytest.mark.parametrize("puck_first", [True, False])
def test_of_two_safety_readings_apart_the_one_that_fits_as_the_button_holds_its_name(puck, puck_first):
    """bench/solve.py beside the look-alikes: the yellow puck, read as the safety button more strongly
    than the button itself, took its name in 16 of 40 `three` scenes' first looks."""
    from domains import user_objects

    rest = max(user_objects.load(puck).resting_poses, key=lambda r: r.probability).name
    scene = table_view(PLACED, clutter=(Placement(puck, (0.36, 0.05), 0.0, rest),))
    truth = scene[3]
    at_puck = truth[puck].copy()
    at_puck[2, 3] = truth["safety_button"][2, 3]  # read standing, with the head at its height above the puck
    readings = [_read(at_puck), _read(truth["safety_button"])]
    scores = [0.97, 0.95] if puck_first else [0.95, 0.97]
    labels, poses = _prior(scene, readings, scores)
    assert labels == [UNKNOWN_BUTTON, "safety_button"]
    shift, _ = P.error(poses[1], truth["safety_button"])
    assert shift < 0.002, shift


def _apart_readings(scene, puck_reading, inventory=INVENTORY):
    """Two placed safety readings apart (table frame), the puck's the stronger; through the rule alone,
    as `prior_poses` calls it after placing them. A renamed reading keeps its place."""
    image, K, T_cam_table, _ = scene
    aligner = EdgeAligner(image, K, T_cam_table)
    labels, scores = ["safety_button", "safety_button"], [0.93, 0.86]
    out = [puck_reading(aligner), scene[3]["safety_button"].copy()]
    _one_large_button(labels, scores, out, (), inventory, lambda name, i: out[i], aligner)
    return labels


def _rest(name: str, rest: str) -> np.ndarray:
    from domains.buttons.catalogue import BUTTONS

    return next(r.pose for r in BUTTONS[name].resting_poses if r.name == rest)


def test_a_puck_read_lying_does_not_take_the_name_from_a_standing_button_whose_head_fits(puck):
    """bench/solve.py beside the look-alikes, `three` seeds 23 and 30: after two insertions the puck,
    read more strongly than the button, was fitted as a safety button on its side (1.6-2.1 px over
    the body) where the standing button's body costs 2.0-2.2 at its true pose; kept by score, the
    puck held the name lying, and the task had nothing to pick."""
    from domains import user_objects

    rest = max(user_objects.load(puck).resting_poses, key=lambda r: r.probability).name
    scene = table_view(PLACED, clutter=(Placement(puck, (0.36, 0.05), 0.0, rest),))

    def lying_on_the_puck(aligner):
        at = P.make((*scene[3][puck][:2, 3], 0.0), P.rot_z(0.8)) @ _rest("safety_button", "side")
        return aligner.fit("safety_button", "side", at)[0]  # the body's best lying fit there

    assert _apart_readings(scene, lying_on_the_puck) == [UNKNOWN_BUTTON, "safety_button"]


def test_a_puck_read_standing_does_not_take_the_name_from_a_lying_button(puck):
    """The other way round: the button on its side, the puck read standing and more strongly. A head
    floating above the puck fits its edges poorly (here 3.3 px; beside the look-alikes in the cell's
    own view 0.95-1.56, a real head under 0.6), so the lying reading is the button. (By the body alone
    a puck read standing kept the name in 2 of 30 scenes with the button on its side.)"""
    from domains import user_objects

    rest = max(user_objects.load(puck).resting_poses, key=lambda r: r.probability).name
    lying = (PLACED[0], Placement("safety_button", (0.46, -0.10), -0.5, "side"))
    scene = table_view(lying, clutter=(Placement(puck, (0.36, 0.05), 0.0, rest),))

    def standing_on_the_puck(aligner):
        at = scene[3][puck].copy()
        at[:3, :3] = np.eye(3)
        at[2, 3] = _rest("safety_button", "upright")[2, 3]
        return aligner.head_fit("safety_button", at)[0]  # the head's best fit there

    assert _apart_readings(scene, standing_on_the_puck) == [UNKNOWN_BUTTON, "safety_button"]
