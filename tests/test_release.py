"""Letting go at line pressure: the fingers open off a safety button's head where, at the throttled
grip's 10 N, pybullet's contacts (their normals on the pads' far side) held them shut."""

from __future__ import annotations

import pytest

pytest.importorskip("torch", reason="posenet extra not installed")
pytest.importorskip("onnxruntime", reason="posenet extra not installed")

from pathlib import Path  # noqa: E402

from bench.solve import episode  # noqa: E402
from skills import gripper  # noqa: E402

# the bench's scene 67, one safety-button insertion, on the poses of the session 13 net (shipped in
# sessions 13-18, kept for this case): the pads stayed shut on the seated head at 10 N (session 10's
# contact fault). The fault hangs on the exact poses: session 19's net sets it off in none of the bench's
# 100 insert_one scenes, nor do the oracle's poses, and on `cell_lite.pt`'s the pads stick even at line
# pressure; so the case is pinned to a checkpoint of its own, kept beside this test (not among the
# package's checkpoints, which an install carries).
CHECKPOINT = Path(__file__).with_name("cell_near_lite_s13.pt")
JOB = (67, "insert_one", 0.0)


# the throttled grip's force, as the release had before (the fault this mends), and line pressure
@pytest.mark.parametrize(("force", "sticks"), [(gripper.FINGER_FORCE, True), (gripper.FINGER_OPEN_FORCE, False)])
def test_the_fingers_open_off_the_seated_head(force, sticks, monkeypatch):
    monkeypatch.setattr(gripper, "FINGER_OPEN_FORCE", force)
    record = episode(JOB, "posenet", str(CHECKPOINT))
    stuck = [e for e in record["events"] if e["event"] == "fingers stuck"]
    if sticks:
        assert stuck and not record["success"], "the 10 N release no longer sticks here: pick another case"
    else:
        assert not stuck and record["success"], record["events"]
        assert record["inserts"] == [{"button": "safety_button", "ok": True}]
