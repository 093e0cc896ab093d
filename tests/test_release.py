"""Letting go at line pressure: the fingers open off a safety button's head where, at the throttled
grip's 10 N, pybullet's contacts (their normals on the pads' far side) once held them shut."""

from __future__ import annotations

import pytest

pytest.importorskip("torch", reason="posenet extra not installed")
pytest.importorskip("onnxruntime", reason="posenet extra not installed")

from pathlib import Path  # noqa: E402

from bench.solve import episode  # noqa: E402
from skills import gripper  # noqa: E402

# the bench's scene 67, one safety-button insertion, on the poses of the session 13 net (shipped in
# sessions 13-18, kept for this case): on the machines of sessions 10-25 the pads stayed shut on the
# seated head at the throttled grip's 10 N (session 10's contact fault), and line pressure opened them.
# The fault hangs on the last bits of the poses: session 19's net sets it off in none of the bench's 100
# insert_one scenes, nor do the oracle's poses (exact, or 1-3 mm noise on the 30 safety scenes, session
# 26), and on another CPU (session 26's AMD EPYC) the s13 net's float rounding no longer sets it off at
# 10 N either. So what is asserted is the release at line pressure on the case that once stuck; noticing
# fingers that stay shut is tested by injecting the fault (tests/test_faults.py), which needs no luck.
CHECKPOINT = Path(__file__).with_name("cell_near_lite_s13.pt")
JOB = (67, "insert_one", 0.0)


def test_the_fingers_open_off_the_seated_head_at_line_pressure():
    assert gripper.FINGER_OPEN_FORCE > gripper.FINGER_FORCE  # the release pushes harder than the grip
    record = episode(JOB, "posenet", str(CHECKPOINT))
    stuck = [e for e in record["events"] if e["event"] == "fingers stuck"]
    assert not stuck and record["success"], record["events"]
    assert record["inserts"] == [{"button": "safety_button", "ok": True, "after_true_pick": True}]
