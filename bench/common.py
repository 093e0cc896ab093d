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

from domains import atomic

RESULTS = Path(__file__).resolve().parent / "results"


def parser(description: str, scenes: int, workers: int = 1) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scenes", type=int, default=scenes, help=f"number of seeded scenes (default {scenes})")
    p.add_argument("--workers", type=int, default=workers, help="parallel worker processes (default %(default)s)")
    p.add_argument("--resume", action="store_true", help="keep finished scenes from the last run and do the rest")
    p.add_argument("--out", type=Path, default=RESULTS, help="results folder (default bench/results)")
    return p


write_json = atomic.write_json  # every result file: atomically, numpy scalars as numbers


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


def worker_threads(workers: int) -> None:
    """One torch thread per worker process when several share the cores, all of them for one. Called in
    the process that runs the work: `run_scenes` spawns its workers, so a setting made in the parent
    never reaches them."""
    import torch

    torch.set_num_threads(1 if workers > 1 else torch.get_num_threads())


def machine() -> dict[str, Any]:
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d"),
    }


def train_arm(
    data: Path, run: Path, samples: int, epochs: int = 1, preset: str = "lite", init: Path | None = None
) -> dict:
    """Train one arm of a same-compute comparison: `preset` (`lite`) from the pretrained start, or from
    the weights of `init` (a trained checkpoint: a fine-tune, where one epoch from ImageNet says how fast
    a set teaches, not how well), Adam 1e-4, patience 2, `epochs` epochs of `samples` samples each.
    Compute is counted in samples, not wall time, so an arm trained beside another job has seen exactly
    as much as one trained alone. An arm already trained with the same settings (`run/arm.json`) is
    kept; a killed one resumes."""
    from perception.posenet.train import TrainConfig, train

    settings = {"data": str(data), "samples": samples, "epochs": epochs}
    if preset != "lite":  # the arms of earlier runs, all `lite`, recorded no preset
        settings["preset"] = preset
    if init is not None:  # likewise: the from-ImageNet arms recorded no start
        settings["init"] = str(init)
    done = run / "arm.json"
    if (run / "model.pt").exists() and done.exists():
        kept = json.loads(done.read_text())
        if {k: v for k, v in kept.items() if k != "train_minutes"} == settings:  # a key either lacks differs
            return kept
    cfg = TrainConfig(
        data=str(data),
        preset=preset,
        patience=2,
        epochs=epochs,
        steps_per_epoch=samples // 8,
        init=None if init is None else str(init),
    )
    result = train(cfg, run)
    settings["train_minutes"] = round(result["elapsed_s"] / 60, 1)
    write_json(done, settings)
    print(f"{run.name}: {result['epochs_done']} epochs in {result['elapsed_s'] / 60:.1f} min")
    return settings


def ar_dataset(
    out: Path,
    n: int,
    seed: int,
    capture: int,
    distance: str = "cell",
    region: str = "cell",
    decoys: str = "",
    workers: int = 1,
    split=(0.8, 0.1, 0.1),
    environments: tuple[int, ...] = (0,),
    objects: str = "buttons",
) -> dict:
    """An AR dataset of `objects` from `capture` photos taken in the cell (`teachcell dataset generate
    --capture N --distance D --environments E`), parts placed in `region` (`cell`: the cell's workspace;
    `marker`: the thesis's +-16 cm around the marker). Made, finished after a kill, or kept when already
    complete."""
    from app.environments import capture_in, capture_source
    from app.scene import cell_region
    from perception.dataset import DatasetConfig, generate
    from perception.placement import PlacementConfig

    done = out / "dataset.json"
    summary = json.loads(done.read_text()) if done.exists() else {}
    made = summary.get("config", {})
    if summary.get("images") == n and made.get("decoys", "") == decoys and made.get("objects") == objects:
        return summary  # made before: the records would give the same dataset
    backgrounds, skipped = capture_in(list(environments), capture, distance, seed)
    placement = PlacementConfig(*cell_region()) if region == "cell" else PlacementConfig()
    config = DatasetConfig(
        objects=objects,
        n=n,
        seed=seed,
        source=capture_source(capture, distance, list(environments)),
        placement=placement,
        decoys=decoys,
        split=tuple(split),
    )
    return generate(out, backgrounds, config, skipped, workers=workers)


def arm_parser(description: str, base: str, base_help: str, variant: str, runs: str) -> argparse.ArgumentParser:
    """The options of a benchmark that sets one variant arm against a trained base arm: `--BASE` (its
    dataset), `--BASE-run` (its `train_arm` run), `--VARIANT-data` (made under `--runs` unless given),
    `--images` per test set, and the common `--scenes`, `--workers`, `--resume`, `--out`."""
    p = parser(description, scenes=300, workers=2)
    p.add_argument(f"--{base}", type=Path, required=True, help=base_help)
    p.add_argument(f"--{base}-run", type=Path, required=True, help="net trained on it (a train_arm run folder)")
    p.add_argument(f"--{variant}-data", type=Path, help=f"the other arm's dataset (default: RUNS/{variant}_data)")
    p.add_argument("--runs", type=Path, default=Path(runs))
    p.add_argument("--images", type=int, default=200, help="images of each test set scored (default 200)")
    return p


def score_arms(arms: dict[str, Path], tests: dict[str, Path], images: int) -> dict:
    """Each arm's `run/model.pt` on the test split of each test dataset (`images` of it): AP, AD-S and
    ADD-S averages (raw, prior, edges) and false positives per image at the acting score."""
    import tempfile

    from perception.posenet.evaluate import VARIANTS, evaluate

    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for arm, run in arms.items():
            entry = {"run": str(run), "training": json.loads((run / "arm.json").read_text())}
            for where, data in tests.items():
                m = evaluate(data, run / "model.pt", Path(tmp) / arm / where, limit=images, overlays=0)
                entry[where] = {
                    "data": str(data),
                    "images": m["images"],
                    "false_positives_per_image": m["false_positives_per_image"],
                    "at_score": m["false_positives_at_score"],
                    **{k: m[k]["average"] for k in VARIANTS},
                }
            out[arm] = entry
    return out


def print_arms(arms: dict, tests) -> None:
    def f(v, spec: str, scale: float = 1.0) -> str:
        return "n/a" if v is None else format(v * scale, spec)  # nothing detected: no AD-S

    for arm, entry in arms.items():
        for where in tests:
            e = entry[where]
            print(
                f"{arm:10s} {where:18s}: AP {f(e['raw']['ap'], '.3f')}  AD-S edges {f(e['edges']['ads_mm'], '.2f')} mm"
                f"  ADD-S edges {f(e['edges']['adds_correct'], '.1f', 100)} %  FP/image "
                f"{f(e['false_positives_per_image'], '.2f')}"
            )


def finish_arms(result: dict, args, name: str, tests) -> None:
    """Record the run's options, write `OUT/NAME.json` atomically and print each arm's row."""
    from perception.posenet.evaluate import _clean

    result["config"] = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    write_json(args.out / f"{name}.json", _clean(result))
    print_arms(result["arms"], tests)
    print(f"wrote {args.out / (name + '.json')}")
