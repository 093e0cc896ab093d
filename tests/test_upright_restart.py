"""An upright button the network places a few mm off, beside a board: the upright hypothesis is
searched from the lying fit's place too, so a search that stopped on the wrong rim does not lay it
down (`perception.posenet.resting.verify_rest`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.cell import Cell
from app.executor import observe
from app.scene import DEFAULT_EXTRA_MARKERS, Placement, SceneSpec
from perception.posenet.plugin import PosenetPerception, default_checkpoint
from perception.posenet.resting import table_poses
from perception.refine import EdgeAligner, edge_fields

# bench/solve.py's `three` seed 13 with the safety button in the slot it was first taken to: there
# the upright arrow was read lying, and the tree gave up on it ("not pickable: on its side")
PLACEMENTS = (
    Placement("board2", (0.5329595174033174, 0.14212100597282362), 0.6514058831436118, "flat"),
    Placement("board3", (0.4122892722832953, -0.16912021691263146), 0.9350757439523907, "flat"),
    Placement("red_button", (0.3206839959428379, 0.19699544547160214), 3.04611007248221, "upright"),
    Placement("arrow_button", (0.42627066649934114, 0.008519859449749007), -2.4062093773852453, "upright"),
    Placement("safety_button", slot="board3_slot2"),
)


@pytest.fixture(scope="module")
def seen():
    """The shipped net's readings of the scene, and what the acting path needs to place them again."""
    plugin = PosenetPerception(default_checkpoint())
    with Cell(SceneSpec(seed=13, placements=PLACEMENTS, extra_markers=DEFAULT_EXTRA_MARKERS)) as cell:
        observation = observe(cell)
        plugin.perceive(observation)
        truth = np.linalg.inv(cell.marker_pose()) @ cell.pose("arrow_button")
    last = plugin.last
    return plugin, observation, last, truth, edge_fields(last["image"])


@pytest.mark.parametrize("angle", [0.79, 4.71])
def test_an_upright_arrow_read_6_mm_further_off_stands(seen, angle):
    """The network's arrow reading moved 6 mm along the table: from there the upright search alone
    stopped about 5 mm off on the wrong rim and lost to a lying fit (tilted 78 degrees, 2.7-3.0 mm
    off), 3 of 32 such starts; searched again from the lying fit's place, it stands on the button."""
    plugin, observation, last, truth, field = seen
    raw, T_cam_table, k = last["raw"], last["marker_camera"], last["intrinsics"]
    i = next(j for j, d in enumerate(raw) if d.label == "arrow_button")
    along = T_cam_table[:3, :3] @ (0.006 * np.array([np.cos(angle), np.sin(angle), 0.0]))
    moved = list(raw)
    moved[i] = replace(raw[i], t=raw[i].t + along)
    aligner = EdgeAligner(last["image"], k.K, T_cam_table, field)
    labels, poses = table_poses(plugin.predictor, moved, T_cam_table, (), aligner, observation.inventory)
    arrow = poses[i]
    assert labels[i] == "arrow_button"
    assert arrow[2, 2] > 0.99, f"laid down: tilt {np.degrees(np.arccos(np.clip(arrow[2, 2], -1, 1))):.0f} deg"
    assert np.linalg.norm(arrow[:3, 3] - truth[:3, 3]) < 0.003
