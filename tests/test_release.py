"""Letting go: the fingers open off a safety button's head where, at the throttled grip's 10 N,
pybullet's contacts (their normals on the pads' far side) once held them shut, and where such a
contact, kept by the manifold, later pushed the part out of its hole (session 32)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from bench.solve import episode
from skills import gripper

# the first case runs on a posenet checkpoint; the second on the oracle, which needs no extra
needs_posenet = pytest.mark.skipif(
    any(importlib.util.find_spec(m) is None for m in ("torch", "onnxruntime")), reason="posenet extra not installed"
)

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


@needs_posenet
def test_the_fingers_open_off_the_seated_head_at_line_pressure():
    assert gripper.FINGER_OPEN_FORCE > gripper.FINGER_FORCE  # the release pushes harder than the grip
    record = episode(JOB, "posenet", str(CHECKPOINT))
    stuck = [e for e in record["events"] if e["event"] == "fingers stuck"]
    assert not stuck and record["success"], record["events"]
    assert record["inserts"] == [{"button": "safety_button", "ok": True, "after_true_pick": True}]


def _far_side_contacts(grip: gripper.Gripper) -> int:
    """Pad contacts on the held part that carry force with the normal on the pad's far side (more than
    60 degrees from the part's axis towards the pad): such a contact pushes the part into the pad."""
    if grip.held is None:
        return 0
    axis = np.array(pb.getBasePositionAndOrientation(grip.held, physicsClientId=grip.client)[0][:2])
    count = 0
    for finger in grip.fingers:
        for cp in pb.getContactPoints(bodyA=grip.body, linkIndexA=finger, bodyB=grip.held, physicsClientId=grip.client):
            outward = np.asarray(cp[5][:2]) - axis  # from the part's axis to the point on the pad
            normal = np.asarray(cp[7][:2])  # on the part, towards the pad when the contact is sound
            cosine = np.dot(normal, outward) / (np.linalg.norm(normal) * np.linalg.norm(outward) + 1e-12)
            if cosine < -0.5 and cp[9] > 1e-6:  # a pad's corner on the rim may push a part sideways
                count += 1
    return count


def test_no_pad_contact_pushes_the_part_into_the_opening_pad(monkeypatch):
    """With Bullet's default contact breaking threshold (20 mm), the oracle's own scene 67 let go of its
    seated safety button through such contacts, up to 31 N for 30 steps (it stayed seated by luck); on
    posenet's poses they dragged it 3 mm up and 9 degrees over out of its hole (the bench's three seed 42
    and insert_one seed 67, session 32). The cell drops a point that drifts 2 mm, and none is left."""
    seen: list[int] = []
    opening = gripper.Gripper.open

    def watched(grip: gripper.Gripper) -> None:
        step, worst = grip.step, [0]

        def counted() -> None:
            worst[0] = max(worst[0], _far_side_contacts(grip))
            step()

        monkeypatch.setattr(grip, "step", counted)
        opening(grip)
        monkeypatch.setattr(grip, "step", step)
        seen.append(worst[0])

    monkeypatch.setattr(gripper.Gripper, "open", watched)
    record = episode(JOB, "oracle")
    assert record["success"], record["events"]
    assert seen and seen == [0] * len(seen), seen
