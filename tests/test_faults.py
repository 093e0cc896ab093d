"""Injected faults are noticed from the robot's own signals and fresh perception, and recovered from
where the world allows it; where it does not, the report says why. Judged from simulator truth."""

from __future__ import annotations

import pytest

from app.cell import Cell
from app.faults import FaultError, FaultInjector, parse_fault
from app.judge import truth_state
from app.scene import parse_scene
from app.solve import parse_goals, solve
from domains import library
from perception.oracle import OraclePerception

ACTIONS = library.load()
SCENE = {
    "seed": 3,
    "objects": {
        "board2": {"xy": [0.46, -0.16], "yaw": 0.2},
        "board3": {"xy": [0.44, 0.13], "yaw": -0.35},
        "red_button": {"xy": [0.36, -0.01]},
        "arrow_button": {"xy": [0.56, 0.03]},
    },
}
GOAL = ["is_button_in_slot(red_button, board3_slot2)"]


def run(fault: str, seed: int = 0, scene=SCENE):
    spec = parse_scene(scene)
    with Cell(spec) as cell:
        report = solve(
            cell,
            ACTIONS,
            parse_goals(GOAL, spec.object_names),
            OraclePerception(),
            faults=FaultInjector([parse_fault(fault)], seed=seed),
        )
        truth = truth_state(cell)
    assert report.faults and report.faults[0]["fired"], report.faults
    return report, truth


def test_jam_is_detected_and_the_hole_found_or_the_insert_retried():
    r, _ = run("jam@2")
    jam = next(e for e in r.events if e["event"] == "jammed")
    assert jam["above_mm"] > 1.5 and jam["force_N"] > 40
    searched = any(e["event"] == "found the hole" for e in r.events)
    assert r.success and (searched or r.replans == 1)


def test_a_stem_landing_6_mm_off_its_hole_is_found_by_the_search_without_a_re_plan():
    """Under 3 mm of perception error the stem lands up to 9 mm off its hole (bench/solve three at 3 mm:
    6.0, 6.4 and 9.4 mm among the jams of seeds 0, 1 and 5). Rings out to 3.2 mm caught the hole from
    4.7 mm at most (the chamfer's 1.5 mm beyond), and a 6 mm offset was left to a re-plan; the rings
    now reach 6.4 mm."""
    r, _ = run("jam@2:6")
    found = [e["offset_mm"] for e in r.events if e["event"] == "found the hole"]
    assert r.success and r.replans == 0
    assert found and found[0] > 4.0, found


def test_nudged_button_is_missed_then_found_again():
    r, _ = run("nudge@1")
    assert r.success and r.replans == 1
    assert any(e["event"] == "grasp miss" for e in r.events)


def test_missed_detection_fails_a_check_then_recovers():
    r, _ = run("miss@2")
    assert r.success and r.replans == 1
    assert any("missing" in e["detail"] for e in r.log if e["status"] == "FAILURE")


def test_pose_noise_is_recovered_from():
    r, _ = run("noise@2:4")
    assert r.success


def test_dropped_button_is_picked_again_or_reported_unpickable():
    r, truth = run("drop@1")
    assert any(e["event"] == "lost grasp" for e in r.events)
    assert any("missing is_grasped(red_button, gripper)" in e["detail"] for e in r.log)
    if r.success:
        assert r.replans >= 1 and len(r.plans) >= 2
    else:  # it landed on its side: not pickable by the taught top-down skills, and the report says so
        assert r.status == "unsolvable"
        assert "not pickable" in r.log[-1]["detail"] and "red_button" in r.log[-1]["detail"]
        assert "is_on_table(red_button)" not in truth


def test_fingers_that_do_not_open_are_noticed_from_their_width_and_the_release_retried():
    """A release the width signal says did not happen is a failed action, not a part let go: the part
    is still in the hand, and the next plan starts from there."""
    r, truth = run("stick@2")
    stuck = next(e for e in r.events if e["event"] == "fingers stuck")
    assert stuck["part"] == "red_button" and stuck["width_mm"] < stuck["held_mm"] + 2
    assert any("did not open" in e["detail"] for e in r.log if e["status"] == "FAILURE")
    assert r.success and r.replans >= 1 and "is_button_in_slot(red_button, board3_slot2)" in {str(a) for a in truth}


def test_button_on_its_side_is_reported_not_pickable():
    scene = {**SCENE, "objects": {**SCENE["objects"], "red_button": {"xy": [0.36, -0.01], "resting": "side"}}}
    spec = parse_scene(scene)
    with Cell(spec) as cell:
        r = solve(cell, ACTIONS, parse_goals(GOAL, spec.object_names), OraclePerception())
    assert r.status == "unsolvable" and not r.success
    assert "not pickable by the taught skills" in r.log[-1]["detail"] and "red_button" in r.log[-1]["detail"]


@pytest.mark.parametrize("text", ["jam", "jam@x", "melt@1", "jam@0"])
def test_malformed_fault_is_refused(text):
    with pytest.raises(FaultError, match="fault"):
        parse_fault(text)


def test_the_hole_search_never_pushes_the_jammed_part_down_through_the_fingers(monkeypatch):
    """A stem on the rim stops 10-15 mm above its seat. The search once moved unguarded from there to
    4 mm over the seat, so the part slid up in the grasp, the tool reached the seat's height and the
    hole read found with the part on the rim (bench/solve `insert_one` seed 0 at 2 mm noise: 11 mm of
    slip, the part 15 mm above where the hand holds it; `three` seeds 6, 15, 16 at 1 mm). Where the
    search says found, the part is where the hand holds it, and it slipped little on the way. Since
    parts are taken at their rests (session 45) seed 0's stem stops 6.7 mm up; seed 9's, 12.9 mm."""
    from app import executor
    from bench.solve import episode
    from domains import pose as P

    seen = []
    search = executor.CellExecutor._search_hole

    def watched(self, target, label, ref, *rest):
        tool = self.cell.backend.tcp_pose
        in_hand = lambda: (P.inverse(tool()) @ self.cell.pose(self.believed_held))[2, 3]  # noqa: E731
        before = in_hand()
        found = search(self, target, label, ref, *rest)
        held_at = tool() @ self.grip[1]  # where the part is had it not slipped since the grasp
        seen.append((found, in_hand() - before, self.cell.pose(self.believed_held)[2, 3] - held_at[2, 3]))
        return found

    monkeypatch.setattr(executor.CellExecutor, "_search_hole", watched)
    record = episode((9, "insert_one", 2.0))
    jams = [e["above_mm"] for e in record["events"] if e["event"] == "jammed"]
    assert jams and max(jams) > 8, jams  # the stem met the rim, well above the seat
    for found, slip, off in seen:
        assert abs(slip) < 0.002, f"the part slid {slip * 1000:.1f} mm in the grasp during the search"
        if found is not None:
            assert abs(off) < 0.003, f"found, but the part is {off * 1000:.1f} mm off where the hand holds it"
    assert record["success"]


def test_the_hole_search_leaves_no_gap_a_stem_could_fall_through():
    """A stem enters the chamfer from 2 mm off its hole. Eight tries a ring left 5 mm between them at
    6.4 mm, and half the points 7.1 mm off were 1.5-1.9 mm from any try; a marker calibrated 1 mm /
    0.5 degrees off put the safety button's stem 7.1 mm off its hole (posenet, `three` seed 9)."""
    import numpy as np

    from app.executor import search_pattern

    tries = np.array(search_pattern())
    r = np.sqrt(np.random.default_rng(0).uniform(0, 0.008**2, 20_000))  # uniform over the 8 mm disc
    a = np.random.default_rng(1).uniform(0, 2 * np.pi, r.size)
    points = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    gap = np.min(np.linalg.norm(points[:, None] - tries[None], axis=2), axis=1)
    assert gap.max() < 0.0012, f"a point {gap.max() * 1000:.2f} mm from the nearest try"


def test_a_second_hole_off_by_an_error_every_reading_shares_is_found_at_the_first_try():
    """Every reading 5 mm off the same way, as a table marker calibrated 5 mm off puts them: the first
    insertion jams and the search finds its hole; the second hole is as far off, and the first try
    (where the last hole was found) goes in."""
    from dataclasses import replace

    import numpy as np

    from domains import pose as P

    shift = P.make((0.0, -0.005, 0.0))

    class Shifted(OraclePerception):
        def perceive(self, observation, truth=None):
            return [replace(d, pose=shift @ d.pose) for d in super().perceive(observation, truth)]

    goals = ["is_button_in_slot(red_button, board3_slot2)", "is_button_in_slot(arrow_button, board3_slot1)"]
    spec = parse_scene(SCENE)
    with Cell(spec) as cell:
        r = solve(cell, ACTIONS, parse_goals(goals, spec.object_names), Shifted())
    found = [e for e in r.events if e["event"] == "found the hole"]
    assert r.success and r.replans == 0  # judged from simulator truth
    assert len(found) == 2 and found[0]["tries"] > 8 and found[1]["tries"] == 1, found
    assert np.isclose(found[1]["offset_mm"], found[0]["offset_mm"])
