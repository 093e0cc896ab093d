"""A button's size class from the table: a look-alike the network names a safety button (or the other
way round), its box right, is placed as both sizes where the table puts it, and the one whose body
fits the image takes the name; a name that fits keeps it."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import Placement
from domains import pose as P
from domains.buttons.catalogue import UNKNOWN_BUTTON
from perception.posenet.data import hull_box
from perception.posenet.plugin import prior_poses
from perception.refine import EdgeAligner
from tests.views import table_view

PLACED = (
    Placement("red_button", (0.40, 0.10), 0.3, "upright"),
    Placement("safety_button", (0.46, -0.10), -0.5, "upright"),
)


@pytest.fixture(scope="module")
def scene():
    return table_view(PLACED)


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
    image, K, T_cam_table, truth = scene
    box, guess = _guess(scene, name, as_name)
    aligner = EdgeAligner(image, K, T_cam_table)
    labels, poses = prior_poses([as_name], [0.6], [guess], np.linalg.inv(T_cam_table), aligner=aligner, boxes=[box])
    assert labels == [named], aligner.log
    shift, _ = P.error(poses[0], truth[name])
    assert shift < 0.002, (shift, aligner.log)
