"""A button's size class from the table: a look-alike the network names a safety button (or the other
way round), its box right, is placed as both sizes where the table puts it, and the one whose body
fits the image takes the name; a name that fits keeps it. A part the image's edge cuts is weighed
with a wider margin, and a cut red button's head read as a safety button's still takes its size."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import Placement
from domains import pose as P
from domains.buttons.catalogue import UNKNOWN_BUTTON
from perception.posenet.data import cut_by_image, hull_box
from perception.posenet.resting import prior_poses
from perception.refine import EdgeAligner
from tests.views import table_view

PLACED = (
    Placement("red_button", (0.40, 0.10), 0.3, "upright"),
    Placement("safety_button", (0.46, -0.10), -0.5, "upright"),
)


# both at the image's edge, a third to half of them beyond it: the red one on the right, the safety one on
# the left
CUT = (
    Placement("red_button", (0.40, 0.455), 0.3, "upright"),
    Placement("safety_button", (0.46, -0.45), -0.5, "upright"),
)


@pytest.fixture(scope="module")
def scene():
    return table_view(PLACED)


@pytest.fixture(scope="module")
def cut_scene():
    return table_view(CUT)


def _guess(scene, name: str, as_name: str):
    """What a network that took `name` for `as_name` gives: its own box, and the pose it read for
    the wrong body (a mm off, a few degrees tilted), in the table frame."""
    image, K, T_cam_table, truth = scene
    box = hull_box(name, T_cam_table @ truth[name], K)
    return box, P.make((0.001, -0.001, 0.002)) @ truth[name] @ P.make(rotation=P.rot_x(np.radians(4)))


@pytest.mark.parametrize(
    "name, as_name, named",
    [
        ("red_button", "safety_button", UNKNOWN_BUTTON),  # a look-alike's face, not its body, names it
        ("safety_button", "red_button", "safety_button"),
        ("red_button", "red_button", "red_button"),
        ("safety_button", "safety_button", "safety_button"),
    ],
)
def test_a_button_named_with_the_other_size_is_renamed_by_its_body(scene, name, as_name, named):
    _check(scene, name, as_name, named)


@pytest.mark.parametrize(
    "name, as_name, named",
    [
        ("red_button", "safety_button", UNKNOWN_BUTTON),
        ("red_button", "red_button", "red_button"),
        ("safety_button", "safety_button", "safety_button"),
    ],
)
def test_a_button_the_image_cuts_is_weighed_by_its_body_too(cut_scene, name, as_name, named):
    image, K, T_cam_table, truth = cut_scene
    assert cut_by_image(hull_box(name, T_cam_table @ truth[name], K), image.shape[:2])
    _check(cut_scene, name, as_name, named)


def _check(scene, name: str, as_name: str, named: str) -> None:
    image, K, T_cam_table, truth = scene
    box, guess = _guess(scene, name, as_name)
    aligner = EdgeAligner(image, K, T_cam_table)
    labels, poses = prior_poses([as_name], [0.6], [guess], np.linalg.inv(T_cam_table), aligner=aligner, boxes=[box])
    assert labels == [named], aligner.log
    shift, _ = P.error(poses[0], truth[name])
    assert shift < 0.002, (shift, aligner.log)
