"""Solving in the cell on the shipped domain, judged from simulator truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cell import Cell
from app.cli import main
from app.scene import parse_scene
from app.solve import parse_goals, solve
from domains import library
from domains import pose as P
from perception.oracle import OraclePerception

ACTIONS = library.load()
BOARDS = {"board2": {"xy": [0.46, -0.16], "yaw": 0.2}, "board3": {"xy": [0.44, 0.13], "yaw": -0.35}}


def scene(**buttons):
    return parse_scene({"seed": 7, "objects": {**BOARDS, **buttons}})


TABLE = {
    "red_button": {"xy": [0.36, -0.01], "yaw": 0.4},
    "arrow_button": {"xy": [0.56, 0.03]},
    "safety_button": {"xy": [0.33, 0.25]},
}


def run(spec, goals, **kw):
    with Cell(spec) as cell:
        report = solve(cell, ACTIONS, parse_goals(goals, spec.object_names), OraclePerception(), **kw)
    return report


def test_one_insertion():
    r = run(scene(**TABLE), ["is_button_in_slot(red_button, board3_slot2)"])
    assert r.success and r.status == "success" and r.replans == 0
    assert r.plan == ["pick_small(red_button, gripper)", "insert_small(red_button, board3_slot2, gripper)"]
    assert "is_button_in_slot(red_button, board3_slot2)" in r.truth_state


def test_a_part_set_down_tilted_in_the_grasp_stays_seated_when_let_go():
    """Seeded scene 82 of bench/solve: the safety button hangs 1.4 degrees tilted in the grasp after its
    transfer, and set down on board3_slot1 its collar presses 0.3-0.7 mm into the board. Let go there,
    with the pads still pressed into its head, it walked 5 mm up the opening fingers and fell over; the
    executor eases 1 mm off before opening and the grasp lets go once the pads have left the head, so
    it stays seated (judged from simulator truth). Since the checker works in a model of its own (session
    27) the live simulation is no longer saved and restored before each move, and on this seed pybullet's
    contact cache now keeps the pads on the head at the first opening (normals on the wrong side of a
    pad): the executor reads that from the width, re-plans the insertion from the hand, and the second
    release seats it. One re-plan is allowed for that; a walked-up button still fails."""
    from app.scene import random_scene

    with Cell(random_scene(82, allow_side=False, slot_probability=0.0)) as cell:
        goals = parse_goals(["is_button_in_slot(safety_button, board3_slot1)"], cell.scene.object_names)
        report = solve(cell, ACTIONS, goals, OraclePerception())
        seated = cell.pose("safety_button")
    assert report.success and report.replans <= 1, report.status  # success: the goal holds in simulator truth
    assert seated[2, 2] > np.cos(np.radians(3.0))  # upright in its hole


def test_three_buttons_into_three_slots():
    goals = [
        "is_button_in_slot(red_button, board3_slot1)",
        "is_button_in_slot(arrow_button, board3_slot3)",
        "is_button_in_slot(safety_button, board2_slot2)",
    ]
    r = run(scene(**TABLE), goals)
    assert r.success, r.log
    assert len(r.plan) == 6 and all(r.goals_in_truth.values())


def test_move_a_button_from_one_slot_to_another():
    spec = scene(
        red_button=TABLE["red_button"], arrow_button={"slot": "board3_slot1"}, safety_button=TABLE["safety_button"]
    )
    r = run(spec, ["is_button_in_slot(arrow_button, board2_slot2)"])
    assert r.success
    assert r.plan[0] == "take_out_small(arrow_button, gripper, board3_slot1)"
    assert "is_slot_empty(board3_slot1)" in r.truth_state


def test_goal_already_true_is_an_empty_plan():
    spec = scene(red_button={"slot": "board2_slot1"}, arrow_button=TABLE["arrow_button"])
    r = run(spec, ["is_button_in_slot(red_button, board2_slot1)"])
    assert r.success and r.plan == [] and r.plans == [[]]


def test_unsolvable_goal_is_reported_and_nothing_moves():
    spec = scene(safety_button={"slot": "board2_slot1"}, red_button=TABLE["red_button"])
    with Cell(spec) as cell:
        before = cell.pose("safety_button")
        r = solve(
            cell,
            ACTIONS,
            parse_goals(["is_button_in_slot(safety_button, board3_slot2)"], spec.object_names),
            OraclePerception(),
        )
        moved, turned = P.error(cell.pose("safety_button"), before)
        assert moved < 5e-4 and turned < 0.01  # resting in its hole, untouched
    assert not r.success and r.status == "unsolvable" and r.plans == []


def test_cli_solve_writes_report_and_exit_code(tmp_path, capsys):
    spec_path = tmp_path / "scene.yaml"
    spec_path.write_text(scene(**TABLE).to_yaml())
    report = tmp_path / "report.json"
    code = main(
        [
            "solve",
            "--scene",
            str(spec_path),
            "--goal",
            "is_button_in_slot(arrow_button, board3_slot3)",
            "--report",
            str(report),
            "--tree-png",
            str(tmp_path / "tree.png"),
            "--perception",
            "oracle",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    data = json.loads(report.read_text())
    assert data["success"] is True and data["replans"] == 0
    assert data["plan"] and data["final_state"]
    assert "pyperplan ignores action costs" in out
    assert (tmp_path / "tree.png").stat().st_size > 1000


@pytest.mark.parametrize(
    ("goal", "message"),
    [
        ("is_button_in_slot(red_button, board9_slot1)", ("unknown object 'board9_slot1'", "known objects: gripper")),
        ("is_pressed(red_button)", ("unknown predicate 'is_pressed'", "known predicates: is_gripper_empty")),
        ("is_button_in_slot(red_button board3_slot1", ("malformed goal",)),
    ],
)
def test_cli_refuses_bad_goals_in_one_line(goal, message, capsys):
    assert main(["solve", "--seed", "1", "--goal", goal]) == 2
    err = capsys.readouterr().err.strip()
    assert all(m in err for m in message) and "\n" not in err


def test_auto_perception_says_which_plugin_it_chose(capsys):
    import importlib.util
    from types import SimpleNamespace

    from app.cli import _perception
    from perception.posenet.plugin import default_checkpoint

    args = SimpleNamespace(
        perception="auto",
        checkpoint=None,
        no_prior=False,
        no_refine=False,
        noise_mm=0.0,
        noise_deg=0.0,
        dropout=0.0,
        seed=0,
    )
    plugin = _perception(args)
    out = capsys.readouterr().out
    shipped = importlib.util.find_spec("torch") is not None and default_checkpoint() is not None
    assert plugin.name == ("posenet" if shipped else "oracle")
    assert f"perception: {plugin.name} (" in out
