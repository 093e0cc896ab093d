"""Fusing several looks where one leaves a button standing nowhere: the fusion on hand-made readings,
and the executor on a cell whose buttons are all seated, seen through the oracle's noise."""

from __future__ import annotations

import numpy as np
import pytest

import app.executor as executor_module
from app.cell import Cell
from app.executor import CellExecutor
from app.scene import random_scene
from domains import pose as P
from domains.buttons.catalogue import slot_board
from perception.looks import fuse, mean_rotation
from perception.oracle import OraclePerception
from perception.plugin import Detection
from perception.scene import SceneManager


def _at(name: str | None, x: float, yaw_deg: float = 0.0, label: str = "red_button", score: float = 0.9):
    return Detection(label, P.make((x, 0.1, 0.02), P.rot_z(np.radians(yaw_deg))), score, name)


def test_fused_looks_keep_the_median_position_the_mean_rotation_and_what_most_looks_saw():
    looks = [
        [_at("red_button", 0.100, -4.0), _at("board2", 0.0, label="board2"), _at(None, 0.3, label="unknown_button")],
        [_at("red_button", 0.101, 4.0, score=0.7)],
        [_at("red_button", 0.180, 0.0, label="arrow_button")],  # one wild look, under another label too
    ]
    fused = {d.name: d for d in fuse(looks)}
    red = fused["red_button"]
    assert red.pose[0, 3] == pytest.approx(0.101)  # the median: the wild look does not move it
    assert np.allclose(red.pose[:3, :3], np.eye(3), atol=1e-9)  # -4, +4 and 0 degrees average to 0
    assert red.label == "red_button" and red.score == pytest.approx((0.9 + 0.7 + 0.9) / 3)
    assert "board2" not in fused  # seen in one look of three: the others contradict it
    assert fused[None].label == "unknown_button"  # unmatched across looks: the first look's
    assert fuse([looks[0]]) == looks[0]


def test_the_mean_rotation_is_a_rotation():
    from scipy.spatial.transform import Rotation

    rotations = Rotation.from_rotvec(np.random.default_rng(0).normal(0, 0.3, (5, 3))).as_matrix()
    R = mean_rotation(list(rotations))
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.linalg.det(R) == pytest.approx(1.0)


class _Counting(OraclePerception):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls = 0

    def perceive(self, observation, truth=None):
        self.calls += 1
        return super().perceive(observation, truth)


def test_a_seated_button_read_off_its_seat_is_looked_at_again_and_read_seated_more_often(monkeypatch):
    """The oracle at 2 mm reads a truly seated button seated in about half its looks (bench/
    seated_noise.py); three looks fused read it so in most. Seeded looks: the same figures every run."""
    with Cell(random_scene(1, allow_side=False, slot_probability=1.0)) as cell:
        manager = SceneManager(cell.scene.object_names)
        plain = _Counting()
        truth = {a for a in CellExecutor(cell, plain, manager).perceive() if a.predicate == "is_button_in_slot"}
        assert len(truth) == 3 and plain.calls == 1  # a noiseless look leaves nothing standing nowhere

        def seated_share(extra_looks: int) -> tuple[float, int]:
            monkeypatch.setattr(executor_module, "EXTRA_LOOKS", extra_looks)
            hits, calls = [], 0
            for seed in range(30):
                plugin = _Counting(2.0, 2.0, seed=seed)
                state = CellExecutor(cell, plugin, manager).perceive()
                hits += [a in state for a in truth]
                calls += plugin.calls
            return float(np.mean(hits)), calls

        one, one_calls = seated_share(0)
        fused, fused_calls = seated_share(2)
    assert one_calls == 30 and 30 < fused_calls <= 90  # more looks only where one left a button nowhere
    assert one < 0.6 and fused > one + 0.25, (one, fused)


def test_a_seated_buttons_slot_is_placed_by_both_the_board_and_the_button():
    """A take-out's grasp is taught relative to the slot; where the state seats a button in it, the
    button's reading says where the slot is as well as the board's, and the executor takes their mean.
    An empty slot is the board's alone."""
    from dataclasses import replace

    with Cell(random_scene(1, allow_side=False, slot_probability=1.0)) as cell:
        executor = CellExecutor(cell, OraclePerception(), SceneManager(cell.scene.object_names))
        state = executor.perceive()
        button, slot = next(a.args for a in state if a.predicate == "is_button_in_slot")
        board = next(d for d in executor.detections if d.name in ("board2", "board3") and slot.startswith(d.name))
        true_slot = executor.perceived_pose(slot)
        shifted = board.pose.copy()
        shifted[:3, 3] += (0.002, 0.0, 0.0)  # the board read 2 mm off, the button where it is
        executor.detections = [replace(d, pose=shifted) if d is board else d for d in executor.detections]
        fused = executor.perceived_pose(slot)
        assert np.allclose(fused[:3, 3] - true_slot[:3, 3], (0.001, 0.0, 0.0), atol=1e-6)
        empty = next(a.args[0] for a in state if a.predicate == "is_slot_empty")
        holder = slot_board(empty)
        seen = next(d.pose for d in executor.detections if d.name == holder.name)
        assert np.allclose(executor.perceived_pose(empty), holder.slot_poses(seen)[empty])
