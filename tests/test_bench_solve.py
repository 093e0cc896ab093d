"""The loop benchmark's figures from hand-made episode records: an insertion made with a look-alike in
the hand (its pick failed in truth) is not an insertion after a pick."""

from __future__ import annotations

import numpy as np
import pytest

from bench.solve import summarise


def _record(seed: int, picks: list[bool], inserts: list[tuple[bool, bool]]) -> dict:
    return {
        "seed": f"insert_one/{seed}/0",
        "family": "insert_one",
        "noise": 0.0,
        "success": all(picks) and all(ok for ok, _ in inserts),
        "status": "success",
        "replans": 0,
        "plan_s": 0.1,
        "wall_s": 1.0,
        "picks": [{"button": "red_button", "ok": ok} for ok in picks],
        "inserts": [{"button": "red_button", "ok": ok, "after_true_pick": true} for ok, true in inserts],
        "events": [],
        "first_look": None,
    }


def test_an_insertion_with_a_look_alike_in_hand_is_counted_apart():
    records = [
        _record(0, [True], [(True, True)]),
        _record(1, [False], [(False, False)]),  # the cap picked as the red button, then pushed at a slot
        _record(2, [True], [(False, True)]),  # a true pick whose insertion jammed
    ]
    row = summarise(records)["noise_0/insert_one"]
    assert row["insertion_after_pick"] == 0.5
    assert row["insertions_after_a_false_pick"] == 1
    assert abs(row["pick_success"] - 2 / 3) < 1e-9
    old = [
        {**r, "inserts": [{k: v for k, v in i.items() if k != "after_true_pick"} for i in r["inserts"]]}
        for r in records
    ]
    assert abs(summarise(old)["noise_0/insert_one"]["insertion_after_pick"] - 1 / 3) < 1e-9  # records before it


def test_an_insertion_the_tree_believed_is_told_from_one_it_saw_fail():
    from bench.solve import classify

    seen = {**_record(3, [True], [(False, True)]), "success": False, "status": "unsolvable", "believed": False}
    believed = {**_record(4, [True], [(False, True)]), "success": False, "status": "failed", "believed": True}
    assert classify(seen) == "insertion failed, seen"
    assert classify(believed) == "effects perceived, not true"
    row = summarise([seen, believed, _record(5, [True], [(True, True)])])["noise_0/insert_one"]
    assert row["believed_not_true"] == 1
    assert row["failure_causes"] == {"insertion failed, seen": 1, "effects perceived, not true": 1}


def test_a_task_whose_goals_hold_in_truth_but_were_not_seen_is_not_blamed_on_a_recovered_jam():
    """A jam the hole search recovered, the button seated in truth, and the last look read it unseated
    (the oracle at 2 mm does in half its looks): the episode failed at the look, not at the jam."""
    from bench.solve import classify

    jammed = [{"event": "jammed", "label": "6.2 linear move rel. board3_slot3"}]
    goal = {"is_button_in_slot(red_button, board3_slot3)": True}
    record = {**_record(6, [True], [(True, True)]), "success": False, "status": "unsolvable", "events": jammed}
    assert classify({**record, "goals_in_truth": goal}) == "goals true, not perceived"
    missed = {"is_button_in_slot(red_button, board3_slot3)": False}
    assert classify({**record, "goals_in_truth": missed}) == "jam at insertion"
    assert classify(record) == "jam at insertion"  # a record from before the truth was kept


def test_a_pick_false_in_truth_that_the_fingers_did_not_report_is_still_a_grasp_miss():
    """A take-out retried until the re-plans ran out, its picks false in truth with no miss event (the
    finger width read a part held): a grasp miss, not "other"."""
    from bench.solve import classify

    record = {**_record(7, [False, False], []), "success": False, "status": "failed", "believed": False}
    assert classify(record) == "pose error -> grasp miss"


def test_the_loop_through_a_real_sensor_sees_a_noisy_distorted_frame_and_still_inserts(monkeypatch):
    """`bench/solve.py --sensor`: the posenet loop on the camera a real cell has (grey-level noise,
    defocus, a distorting lens the calibration carries), which the plugin must undistort; an episode
    through it is judged from truth like any other."""
    pytest.importorskip("torch", reason="posenet extra not installed")
    import app.cell
    from bench.solve import episode

    seen = []
    built = app.cell.Cell.__init__

    def spy(self, scene, *a, **k):
        seen.append(scene.camera)
        built(self, scene, *a, **k)

    monkeypatch.setattr(app.cell.Cell, "__init__", spy)
    r = episode((0, "insert_one", 0.0), "posenet", sensor=True)
    assert seen and any(seen[0].intrinsics.distortion) and seen[0].noise_sigma > 0 and seen[0].blur_sigma > 0
    assert r["success"], r["events"]
    assert all(v["found"] and v["error_mm"] < 3.0 for k, v in r["first_look"].items() if k[0] != "_" and v["goal"])


def test_a_marker_calibrated_5_mm_off_moves_every_reading_by_it_and_the_search_still_inserts():
    """`bench/solve.py --calibration-error`: the robot is told its table marker 5 mm from where it lies.
    posenet places all it sees through the marker, so every part is read about 5 mm off (the network's
    own error is under a millimetre); the judge keeps the truth, and the insertion still goes in,
    the hole search finding what the error moved."""
    pytest.importorskip("torch", reason="posenet extra not installed")
    from bench.solve import calibration_error, episode

    error = calibration_error(0, 5.0, 0.0)
    assert (
        abs(np.linalg.norm(error[:3, 3]) - 0.005) < 1e-9 and error[2, 3] == 0 and np.allclose(error[:3, :3], np.eye(3))
    )
    r = episode((0, "insert_one", 0.0), "posenet", calibration=(5.0, 0.0))
    errors = [v["error_mm"] for k, v in r["first_look"].items() if k[0] != "_"]
    assert all(4.0 < e < 6.0 for e in errors), errors
    assert r["success"], r["events"]
