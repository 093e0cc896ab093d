"""Every benchmark takes the brief's three options, and a count that would run nothing is refused in one
line before any work starts, rather than writing a results file that claims N = 0."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"
SCRIPTS = sorted(p for p in BENCH.glob("*.py") if p.stem not in ("__init__", "common"))


def test_the_benchmarks_are_found():
    assert {"solve", "posenet", "semantics", "fresh_near"} <= {p.stem for p in SCRIPTS}


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_each_benchmark_takes_scenes_workers_and_resume(script):
    r = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, cwd=BENCH.parent)
    assert r.returncode == 0, r.stderr
    for option in ("--scenes", "--workers", "--resume", "--out"):
        assert option in r.stdout, f"{script.name} lacks {option}"


@pytest.mark.parametrize("bad", [["--scenes", "0"], ["--workers", "-2"], ["--scenes", "ten"]])
def test_a_count_that_runs_nothing_is_a_one_line_error(tmp_path, bad):
    r = subprocess.run(
        [sys.executable, str(BENCH / "dataset.py"), *bad, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=BENCH.parent,
    )
    assert r.returncode == 2
    last = r.stderr.splitlines()[-1]
    assert f"argument {bad[0]}" in last and ">= 1" in last, last
    assert not any(tmp_path.iterdir())  # nothing written


def test_a_resumed_posenet_bench_keeps_the_speed_and_ar_split_it_did_not_measure_again(tmp_path):
    from bench.posenet import keep_earlier

    path = tmp_path / "posenet.json"
    earlier = {
        "fps": {"lite": {"fps": 25.8}},
        "ar_test": {"images": 400},
        "cell_scenes": {"scenes": "earlier"},
        "config": {"fps_frames": 100, "ar_images": 400},
    }
    path.write_text(json.dumps(earlier))
    resumed = {"cell_scenes": {"scenes": "now"}, "config": {"fps_frames": 0, "ar_images": 0}}
    keep_earlier(resumed, path)
    assert resumed["fps"] == earlier["fps"] and resumed["ar_test"] == earlier["ar_test"]
    assert resumed["config"] == {"fps_frames": 100, "ar_images": 400}
    assert resumed["cell_scenes"] == {"scenes": "now"}  # what it measured again is its own
    measured = {"fps": {"lite": {"fps": 30.0}}, "config": {"fps_frames": 50, "ar_images": 0}}
    keep_earlier(measured, path)
    assert measured["fps"] == {"lite": {"fps": 30.0}} and measured["config"]["fps_frames"] == 50
