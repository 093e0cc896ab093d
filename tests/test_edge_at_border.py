"""Edge alignment of a part the image's edge cuts: the points beyond the edge say nothing about the
pose, so the search must not pull the part into the image to make them count."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene import Placement
from domains import pose as P
from perception.refine import EdgeAligner
from tests.views import table_view

SPOT = (0.40, 0.05)
HEIGHT = 0.008  # mid-head (the button's frame is at its body's centre; its face at 16 mm)


@pytest.fixture(scope="module")
def scene():
    return table_view([Placement("red_button", SPOT, 0.0, "upright")])


def _cut_through(image, K, T_cam_table, T_table_obj, height: float):
    """The image cut along the row through the button's axis at `height` in its frame (m): the
    part of it beyond lies outside the image, as for a part at the top of a near photo."""
    p = (T_cam_table @ T_table_obj @ np.array([0.0, 0.0, height, 1.0]))[:3]
    v = K[1, 1] * p[1] / p[2] + K[1, 2]
    row = int(round(v))
    K2 = K.copy()
    K2[1, 2] -= row
    return np.ascontiguousarray(image[row:]), K2


def test_a_button_cut_by_the_image_edge_is_aligned_where_it_stands(scene):
    image, K, T_cam_table, truth = scene
    T = truth["red_button"]
    # the cut through the head, whose face rim and top lie beyond the image's top edge
    cut_image, cut_K = _cut_through(image, K, T_cam_table, T, HEIGHT)
    for push in ((0.003, 0.0), (-0.003, 0.0), (0.0, 0.003), (0.0, -0.003)):
        aligner = EdgeAligner(cut_image, cut_K, T_cam_table)
        found = aligner.button("red_button", P.make((*push, 0.0)) @ T)
        assert np.linalg.norm(found[:2, 3] - T[:2, 3]) < 0.0015, (push, aligner.log)
