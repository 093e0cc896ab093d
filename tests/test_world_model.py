"""The robot plans against its own world model: the fixed cell and what it perceived, with the part in
the hand carried where the grasp put it. A solve is run and every synced model is recorded."""

from __future__ import annotations

import numpy as np

from app.cell import Cell
from app.scene import parse_scene
from app.solve import parse_goals, solve
from domains import library
from domains.buttons.catalogue import BUTTONS
from perception.oracle import OraclePerception

SCENE = {
    "seed": 7,
    "objects": {
        "board2": {"xy": [0.46, -0.16], "yaw": 0.2},
        "board3": {"xy": [0.44, 0.13], "yaw": -0.35},
        "red_button": {"xy": [0.36, -0.01], "yaw": 0.4},
        "arrow_button": {"xy": [0.56, 0.03]},
    },
}


def test_the_part_in_hand_is_carried_by_the_model_and_left_where_it_was_let_go():
    spec = parse_scene(SCENE)
    held_views, after_release = [], []
    with Cell(spec) as cell:
        sync = cell.model.sync

        def recording(q, width, objects, held=None):
            sync(q, width, objects, held)
            assert np.allclose(cell.model.arm.q(), cell.backend.q())  # the model's arm is the robot's
            poses = {n: p[:3, 3].copy() for n, (_, p) in cell.model.objects.items()}
            view = (held, poses, cell.model.arm.tcp_pose()[:3, 3].copy(), cell.pose("red_button")[:3, 3].copy())
            (held_views if held else after_release).append(view)

        cell.model.sync = recording
        goals = parse_goals(["is_button_in_slot(red_button, board3_slot2)"], spec.object_names)
        report = solve(cell, library.load(), goals, OraclePerception())
    assert report.success, report.status
    assert held_views, "no move was checked with the part in the hand"
    for held, poses, tcp, true in held_views:
        assert held == "red_button"
        assert np.linalg.norm(poses[held] - true) < 0.004  # believed in the hand where it truly is
        assert np.linalg.norm(poses[held] - tcp) < 0.03
        # no second red button left behind on the table where it was picked up
        assert [n for n in poses if n.startswith("red_button")] == ["red_button"]
        assert all(np.linalg.norm(p - poses[held]) > 0.03 for n, p in poses.items() if n != held and n in BUTTONS)
    # after the release and before the next look, the button is believed in its slot, where it is
    last = after_release[-1]
    assert np.linalg.norm(last[1]["red_button"] - last[3]) < 0.004
    assert set(last[1]) == {"board2", "board3", "red_button", "arrow_button"}
