"""Look-alikes told apart by looking closer: the candidate is held up to the camera, then kept, put
back and the other one taken, or, if its face stays unreadable, put back and the episode `ambiguous`."""

from __future__ import annotations

import pytest

from app.cell import Cell
from app.scene import parse_scene
from app.solve import parse_goals, solve
from domains import library
from perception.oracle import OraclePerception

BOARDS = {"board2": {"xy": [0.46, -0.16], "yaw": 0.2}, "board3": {"xy": [0.44, 0.13], "yaw": -0.35}}
RED = {"xy": [0.36, -0.01], "yaw": 0.4}
ARROW = {"xy": [0.56, 0.03]}
SAFETY = {"xy": [0.33, 0.25]}
GOAL = "is_button_in_slot(red_button, board3_slot2)"


def run(buttons: dict, readable_height: float = 0.12):
    spec = parse_scene({"seed": 7, "objects": {**BOARDS, **buttons, "safety_button": SAFETY}})
    # the oracle with hidden faces: both look-alikes are `unknown_button` until one is held up high
    perception = OraclePerception(hide_faces=True, readable_height=readable_height)
    with Cell(spec) as cell:
        return solve(cell, library.load(), parse_goals([GOAL], spec.object_names), perception)


def _seen(report) -> list[str]:
    return [e["saw"] for e in report.events if e["event"] == "inspected"]


@pytest.mark.parametrize(
    ("buttons", "saw", "plan"),
    [
        ({"red_button": RED, "arrow_button": ARROW}, "red_button", ["insert_small(red_button, board3_slot2, gripper)"]),
        (
            {"arrow_button": ARROW, "red_button": RED},  # the first candidate is the wrong one
            "arrow_button",
            ["pick_small(red_button, gripper)", "insert_small(red_button, board3_slot2, gripper)"],
        ),
    ],
)
def test_the_wanted_look_alike_is_found_by_showing_a_candidate_to_the_camera(buttons, saw, plan):
    r = run(buttons)
    assert _seen(r) == [saw]
    assert r.success and r.status == "success" and r.plan == plan
    assert GOAL in r.truth_state and "is_on_table(arrow_button)" in r.truth_state  # the other one put back


def test_a_face_that_stays_unreadable_stops_the_episode_ambiguous_with_the_part_put_back():
    r = run({"red_button": RED, "arrow_button": ARROW}, readable_height=9.0)
    assert _seen(r) == ["unreadable"]
    assert r.status == "ambiguous" and not r.success and r.plans == []
    assert {"is_on_table(red_button)", "is_on_table(arrow_button)", "is_gripper_empty(gripper)"} <= set(r.truth_state)
