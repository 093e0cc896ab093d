"""What every benchmark shares: --scenes/--workers/--resume, per-scene records, atomic results.

Per-scene records are appended to `bench/results/NAME.partial.jsonl` as they finish, so a killed run
resumes with `--resume` where it stopped; the summary JSON is written atomically with N, the config
and the machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable, Iterable
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from tqdm import tqdm

RESULTS = Path(__file__).resolve().parent / "results"


def parser(description: str, scenes: int, workers: int = 1) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scenes", type=int, default=scenes, help=f"number of seeded scenes (default {scenes})")
    p.add_argument("--workers", type=int, default=workers, help="parallel worker processes (default %(default)s)")
    p.add_argument("--resume", action="store_true", help="keep finished scenes from the last run and do the rest")
    p.add_argument("--out", type=Path, default=RESULTS, help="results folder (default bench/results)")
    return p


def write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float) + "\n")
    tmp.replace(path)


def run_scenes(
    name: str,
    work: Callable[[int], dict],
    seeds: Iterable[int],
    workers: int,
    resume: bool,
    out: Path = RESULTS,
) -> list[dict]:
    """Run `work(seed)` for each seed (in worker processes when workers > 1), keeping records on disk."""
    out.mkdir(parents=True, exist_ok=True)
    partial = out / f"{name}.partial.jsonl"
    done: dict[int, dict] = {}
    if resume and partial.exists():
        for line in partial.read_text().splitlines():
            if line.strip():
                rec = json.loads(line)
                done[rec["seed"]] = rec
    elif partial.exists():
        partial.unlink()
    todo = [s for s in seeds if s not in done]
    with partial.open("a") as log, tqdm(total=len(todo), desc=name, unit="scene") as bar:
        if workers > 1:
            with get_context("spawn").Pool(workers) as pool:
                for rec in pool.imap_unordered(work, todo):
                    log.write(json.dumps(rec, default=float) + "\n")
                    log.flush()
                    done[rec["seed"]] = rec
                    bar.update()
        else:
            for seed in todo:
                rec = work(seed)
                log.write(json.dumps(rec, default=float) + "\n")
                log.flush()
                done[seed] = rec
                bar.update()
    return [done[s] for s in sorted(done)]


def machine() -> dict[str, Any]:
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d"),
    }


def train_arm(data: Path, run: Path, minutes: float, samples: int) -> dict:
    """Train one arm of a same-compute comparison: the `lite` preset from the pretrained start, patience
    2, `samples` per epoch, `minutes` of wall clock. An arm already trained with the same settings
    (`run/arm.json`) is kept."""
    from perception.posenet.train import TrainConfig, train

    settings = {"data": str(data), "minutes": minutes, "samples": samples}
    done = run / "arm.json"
    if (run / "model.pt").exists() and done.exists() and json.loads(done.read_text()) == settings:
        return settings
    cfg = TrainConfig(
        data=str(data), preset="lite", patience=2, steps_per_epoch=samples // 8, time_budget_s=minutes * 60
    )
    result = train(cfg, run)
    write_json(done, settings)
    print(f"{run.name}: {result['epochs_done']} epochs in {result['elapsed_s'] / 60:.1f} min")
    return settings
