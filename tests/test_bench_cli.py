"""Every benchmark takes the brief's three options, and a count that would run nothing is refused in one
line before any work starts, rather than writing a results file that claims N = 0."""

from __future__ import annotations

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
