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


def at_least_one(text: str) -> int:
    """A count of scenes or workers: zero would run nothing and still write a results file with N = 0,
    which reads as a measurement; a negative one is a typo. Either is refused before any work starts."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number; give one >= 1") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} runs nothing; give a whole number >= 1")
    return value


def parser(description: str, scenes: int, workers: int = 1) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scenes", type=at_least_one, default=scenes, help=f"number of seeded scenes (default {scenes})")
    p.add_argument(
        "--workers", type=at_least_one, default=workers, help="parallel worker processes (default %(default)s)"
    )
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
        lines = partial.read_text().splitlines()
        for k, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                if any(later.strip() for later in lines[k + 1 :]):  # a kill cuts short only the last record
                    raise SystemExit(
                        f"{partial}: line {k + 1} is not a JSON record; move the file aside to start over"
                    ) from None
                # the cut record is run again, and its half line must not stay before the next record
                atomic.write_text(partial, "".join(f"{kept}\n" for kept in lines[:k]))
                break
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
        "cpu": cpu(),
        "date": time.strftime("%Y-%m-%d"),
    }


def cpu() -> str:
    """The processor, as far as timings need it: machines of one kind differ by a generation, and the
    network's time with them (the lite preset's 32 ms a frame on an AVX2 core was 15.5 ms on one with
    AVX-512 VNNI), so a speed figure is only comparable beside the same line."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown"

    def field(key: str) -> str:  # the first processor's line named exactly `key` ("model", not "model name")
        pairs = (ln.split(":", 1) for ln in info.splitlines() if ":" in ln)
        return next((value.strip() for name, value in pairs if name.strip() == key), "?")

    flags = set(field("flags").split())
    vector = " ".join(
        f for f in ("avx2", "avx512f", "avx512_vnni", "avx_vnni", "avx512_bf16", "amx_tile") if f in flags
    )
    return f"{field('model name')} (family {field('cpu family')}, model {field('model')}; {vector or 'no AVX2'})"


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


CELL_NET = "perception/posenet/checkpoints/cell_lite.pt"  # a trained start for fine-tuned arms


def fine_tune_options(p: argparse.ArgumentParser) -> None:
    """`--init CHECKPOINT` (every arm fine-tuned from one trained net, the start scored beside them) and
    `--tag NAME` (results in `NAME_TAG.json`, so a fine-tune does not overwrite the from-ImageNet run)."""
    p.add_argument(
        "--init", type=Path, default=None, help=f"fine-tune every arm from this checkpoint (e.g. {CELL_NET})"
    )
    p.add_argument("--tag", default="", help="suffix of the results file: NAME_TAG.json")


def check_init(args: argparse.Namespace, bench: str) -> None:
    if args.init is not None and not args.init.exists():
        raise SystemExit(f"{bench}: --init {args.init}: no such checkpoint (e.g. {CELL_NET})")


def arm_parser(description: str, base: str, base_help: str, variant: str, runs: str) -> argparse.ArgumentParser:
    """The options of a benchmark that sets one variant arm against a base arm: `--BASE` (its dataset),
    either `--BASE-run` (a trained `train_arm` run; the variant gets its settings) or `--init` (both arms
    fine-tuned from one checkpoint for `--samples` x `--epochs`), `--VARIANT-data` (made under `--runs`
    unless given), `--images` per test set, `--tag`, and the common `--scenes`, `--workers`, `--resume`,
    `--out`."""
    p = parser(description, scenes=300, workers=2)
    p.add_argument(f"--{base}", type=Path, required=True, help=base_help)
    p.add_argument(f"--{base}-run", type=Path, help="net trained on it (a train_arm run folder); or --init")
    p.add_argument(f"--{variant}-data", type=Path, help=f"the other arm's dataset (default: RUNS/{variant}_data)")
    p.add_argument("--runs", type=Path, default=Path(runs))
    p.add_argument("--images", type=int, default=200, help="images of each test set scored (default 200)")
    p.add_argument("--samples", type=int, default=3200, help="samples an epoch of each arm, with --init (3200)")
    p.add_argument("--epochs", type=int, default=1, help="epochs of each arm, with --init (default 1)")
    fine_tune_options(p)
    return p


def comparison_nets(
    args: argparse.Namespace, base: tuple[str, str, Path], variant: tuple[str, str, Path], bench: str
) -> dict[str, tuple[Path, dict]]:
    """The nets an `arm_parser` benchmark scores, as arm label -> (checkpoint, how it was trained);
    `base` and `variant` are (option name, arm label, dataset). Without `--init` the variant is trained
    under RUNS/ with `--BASE-run`'s settings, so both arms have seen as many samples. With it both are
    fine-tuned from the checkpoint under RUNS/OPTION_from_STEM, and the start is scored too (arm
    `start`): what each dataset added to it is the figure, not what one epoch from ImageNet reaches."""
    (base_opt, base_label, base_data), (variant_opt, variant_label, variant_data) = base, variant
    base_run = getattr(args, f"{base_opt}_run")
    if (base_run is None) == (args.init is None):
        raise SystemExit(
            f"{bench}: give --{base_opt}-run (a trained arm) or --init (a checkpoint), not both or neither"
        )
    if args.init is None:
        settings = json.loads((base_run / "arm.json").read_text())
        variant_run = args.runs / variant_opt
        train_arm(variant_data, variant_run, settings["samples"], settings["epochs"])
        return {base_label: trained_net(base_run), variant_label: trained_net(variant_run)}
    check_init(args, bench)
    nets = {}
    for opt, label, data in ((base_opt, base_label, base_data), (variant_opt, variant_label, variant_data)):
        run = args.runs / f"{opt}_from_{args.init.stem}"
        nets[label] = (run / "model.pt", train_arm(data, run, args.samples, args.epochs, init=args.init))
    nets["start"] = start_net(args.init)
    return nets


def start_net(init: Path) -> tuple[Path, dict]:
    """A fine-tune's start checkpoint as an arm, (checkpoint, how it was trained): scored beside the
    arms fine-tuned from it, so what each dataset added is the figure."""
    return init, {"init": str(init), "samples": 0}


def trained_net(run: Path) -> tuple[Path, dict]:
    """A `train_arm` run folder as (its checkpoint, how it was trained)."""
    return run / "model.pt", json.loads((run / "arm.json").read_text())


def score_arms(nets: dict[str, tuple[Path, dict]], tests: dict[str, Path], images: int) -> dict:
    """Each arm's checkpoint on the test split of each test dataset (`images` of it): AP, AD-S and
    ADD-S averages (raw, prior, edges) and false positives per image at the acting score, as the network
    reads them and after the acting path."""
    import tempfile

    from perception.posenet.evaluate import VARIANTS, evaluate

    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for arm, (checkpoint, training) in nets.items():
            entry = {"checkpoint": str(checkpoint), "training": training}
            for where, data in tests.items():
                m = evaluate(data, checkpoint, Path(tmp) / arm / where, limit=images, overlays=0)
                entry[where] = {
                    "data": str(data),
                    "images": m["images"],
                    "false_positives_per_image": m["false_positives_per_image"],
                    "false_positives_per_image_as": m["false_positives_per_image_as"],
                    "false_positives_per_image_acting": m["false_positives_per_image_acting"],
                    "false_positives_per_image_acting_as": m["false_positives_per_image_acting_as"],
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
                f" (acting {f(e.get('false_positives_per_image_acting'), '.2f')})"
            )


def finish_arms(result: dict, args, name: str, tests) -> None:
    """Record the run's options, write `OUT/NAME.json` (`NAME_TAG.json` with `--tag`) atomically and print
    each arm's row."""
    from perception.posenet.evaluate import _clean

    result["config"] = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    path = args.out / (f"{name}_{args.tag}.json" if args.tag else f"{name}.json")
    write_json(path, _clean(result))
    print_arms(result["arms"], tests)
    print(f"wrote {path}")
