"""The benchmarks' shared runner: per-scene records kept on disk as they finish, so a killed run goes
on with `--resume` where it stopped, and a record the kill cut short is run again, not lost or fatal."""

from __future__ import annotations

import json

import pytest

from bench.common import run_scenes


class Work:
    """A stand-in scene: its record says which seed it was and that it ran in this call."""

    def __init__(self):
        self.ran: list[int] = []

    def __call__(self, seed: int) -> dict:
        self.ran.append(seed)
        return {"seed": seed, "value": seed * seed}


def test_a_resumed_run_does_only_the_scenes_left_and_redoes_one_cut_short(tmp_path):
    first = Work()
    run_scenes("demo", first, range(3), 1, False, tmp_path)
    partial = tmp_path / "demo.partial.jsonl"
    # a kill in the middle of writing the fourth record leaves half a line
    partial.write_text(partial.read_text() + '{"seed": 3, "val')
    again = Work()
    records = run_scenes("demo", again, range(5), 1, True, tmp_path)
    assert again.ran == [3, 4]
    assert [r["seed"] for r in records] == [0, 1, 2, 3, 4]
    assert [r["value"] for r in records] == [0, 1, 4, 9, 16]
    lines = partial.read_text().splitlines()
    assert [json.loads(line)["seed"] for line in lines] == [0, 1, 2, 3, 4]  # every line whole


def test_without_resume_a_run_starts_over(tmp_path):
    run_scenes("demo", Work(), range(2), 1, False, tmp_path)
    again = Work()
    assert [r["seed"] for r in run_scenes("demo", again, range(2), 1, False, tmp_path)] == [0, 1]
    assert again.ran == [0, 1]


def test_a_damaged_record_before_the_last_is_a_one_line_error(tmp_path):
    (tmp_path / "demo.partial.jsonl").write_text('{"seed": 0}\nnot json\n{"seed": 2}\n')
    with pytest.raises(SystemExit, match="line 2 is not a JSON record"):
        run_scenes("demo", Work(), range(3), 1, True, tmp_path)
