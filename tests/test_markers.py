"""The table frame from several markers, and edge alignment of parts on the table."""

from __future__ import annotations

import numpy as np
import pytest

from app.cell import Cell
from app.scene import DEFAULT_EXTRA_MARKERS, SceneError, parse_scene, random_scene
from domains import pose as P
from domains.buttons.catalogue import BOARDS
from perception.aruco import detect, detect_table, find_markers
from perception.refine import TRUNCATE_PX, EdgeAligner, edge_field


@pytest.fixture(scope="module")
def cell():
    with Cell(random_scene(3, allow_side=False)) as c:
        yield c


def _error_at_workspace(cell, camera_to_table: np.ndarray) -> float:
    """How far a point the camera sees at the workspace centre lands from where it truly is (m)."""
    believed_camera = cell.marker_pose() @ np.linalg.inv(camera_to_table)
    point = np.array([0.42, 0.0, 0.0, 1.0])
    return float(np.linalg.norm((believed_camera @ np.linalg.inv(cell.camera_pose) @ point - point)[:3]))


def test_four_markers_pin_the_table_where_one_cannot(cell):
    k = cell.scene.camera.intrinsics
    image = cell.render().rgb
    one = detect(image, k.K, k.distortion, cell.scene.marker.id, cell.scene.marker.size)
    to_table = np.linalg.inv(cell.marker_pose())
    layout = [(i, size, to_table @ pose) for i, size, pose in cell.marker_layout()]
    assert len(layout) == 1 + len(DEFAULT_EXTRA_MARKERS)
    four = detect_table(image, k.K, k.distortion, layout)
    single_error, joint_error = (
        _error_at_workspace(cell, one.camera_to_marker),
        _error_at_workspace(cell, four.camera_to_marker),
    )
    assert single_error > 0.004  # one 6 cm marker at 66 cm: millimetres off (7.7 mm measured)
    assert joint_error < 0.001 and joint_error < single_error / 5
    assert sorted(four.ids) == sorted(i for i, _, _ in layout) and one.ids == (cell.scene.marker.id,)
    # with only the first marker listed, the joint solve is the single-marker one
    alone = detect_table(image, k.K, k.distortion, layout[:1])
    assert np.allclose(alone.camera_to_marker, one.camera_to_marker)


def test_markers_are_looked_for_where_they_were_and_anywhere_when_gone(cell):
    """A fixed camera's next frame searches last frame's marker boxes only: the same corners as the
    whole-image pass; a marker no longer in its box sends the search back to the whole image."""
    image = cell.render().rgb
    whole = find_markers(image)
    assert len(whole) == 1 + len(DEFAULT_EXTRA_MARKERS)
    near = find_markers(image, whole)
    assert sorted(near) == sorted(whole)
    assert max(np.abs(near[i] - whole[i]).max() for i in whole) < 0.01
    # every marker believed 150 px to the right of where it is: none is in its box, all are found
    moved = {i: c + np.array([150.0, 0.0]) for i, c in whole.items()}
    again = find_markers(image, moved)
    assert sorted(again) == sorted(whole) and max(np.abs(again[i] - whole[i]).max() for i in whole) < 0.01
    # one marker covered: its box finds nothing, the whole image is searched and the rest still come back
    covered = image.copy()
    x0, y0 = whole[0].min(axis=0).astype(int) - 5
    x1, y1 = whole[0].max(axis=0).astype(int) + 5
    covered[y0:y1, x0:x1] = 128
    assert sorted(find_markers(covered, whole)) == sorted(i for i in whole if i != 0)


def test_scene_files_declare_extra_markers_and_refuse_a_repeated_id():
    spec = parse_scene({"objects": {}, "extra_markers": [{"id": 4, "xy": [0.2, 0.3]}]})
    assert [m.id for m in spec.extra_markers] == [4]
    again = parse_scene(yaml_round_trip(spec))
    assert again.extra_markers == spec.extra_markers
    with pytest.raises(SceneError, match="used twice"):
        parse_scene({"objects": {}, "extra_markers": [{"id": 0, "xy": [0.2, 0.3]}]})


def yaml_round_trip(spec):
    import yaml

    return yaml.safe_load(spec.to_yaml())


def test_edge_alignment_brings_perturbed_parts_back_onto_their_edges(cell):
    """From the true pose pushed 6 mm and turned 12 degrees (a board) or pushed 5 mm (a button), the
    alignment returns to within a millimetre and a degree, from the image alone."""
    k = cell.scene.camera.intrinsics
    T_cam_table = np.linalg.inv(cell.camera_pose) @ cell.marker_pose()
    to_table = np.linalg.inv(cell.marker_pose())
    aligner = EdgeAligner(cell.render().rgb, k.K, T_cam_table)
    for board in BOARDS:
        truth = to_table @ cell.pose(board)
        pushed = P.make((0.004, -0.0045, 0.0)) @ truth @ P.make(rotation=P.rot_z(np.radians(12)))
        found = aligner.board(board, pushed)
        shift, turn = P.error(BOARDS[board].canonical(found), BOARDS[board].canonical(truth))
        assert shift < 0.001 and np.degrees(turn) < 1.0, (board, shift, np.degrees(turn))
    for button in ("red_button", "arrow_button"):
        truth = to_table @ cell.pose(button)
        if truth[2, 2] < 0.99 or any(p.name == button and p.slot for p in cell.scene.placements):
            continue
        found = aligner.button(button, P.make((-0.003, 0.004, 0.0)) @ truth)
        assert np.linalg.norm(found[:2, 3] - truth[:2, 3]) < 0.001
    assert all(entry["edge_px"][1] <= entry["edge_px"][0] for entry in aligner.log)


def test_a_detection_centred_on_a_marker_seen_whole_is_the_marker_itself(cell):
    """Boards and markers are both flat dark-edged rectangles; a part cannot lie on a marker the camera
    sees whole, so a detection there is dropped, and a part beside the marker is kept."""
    from perception.posenet.plugin import on_seen_marker

    to_table = np.linalg.inv(cell.marker_pose())
    layout = [(i, size, to_table @ pose) for i, size, pose in cell.marker_layout()]
    T_table_cam = to_table @ cell.camera_pose
    to_camera = np.linalg.inv(T_table_cam)
    for _, size, T_marker in layout:
        # centres along the camera ray at any depth: what counts is where the ray meets the table
        on = (to_camera @ T_marker @ np.array([0.4 * size, -0.4 * size, 0.0, 1.0]))[:3] * 0.9
        beside = (to_camera @ T_marker @ np.array([0.5 * size + 0.01, 0.0, 0.0, 1.0]))[:3] * 1.1
        assert on_seen_marker(on, T_table_cam, layout) and not on_seen_marker(beside, T_table_cam, layout)
        assert not on_seen_marker(on, T_table_cam, [m for m in layout if m[2] is not T_marker])  # not seen


def test_an_edge_of_hue_alone_is_an_edge():
    """The cell's grey boards and brown table are nearly one grey level (126 against 125.6): an edge
    field of the grey image alone misses a board's outline and its search turned tens of degrees off."""
    brown = np.array([150, 120, 90], np.uint8)
    grey_level = int(round(float(np.dot([0.299, 0.587, 0.114], brown))))
    image = np.tile(brown, (200, 200, 1))
    image[60:140, 60:140] = grey_level
    field = edge_field(image)
    outline = np.r_[field[60, 70:130], field[139, 70:130], field[70:130, 60], field[70:130, 139]]
    assert outline.max() < 1.5
    assert field[100, 100] == TRUNCATE_PX and field[10, 10] == TRUNCATE_PX
