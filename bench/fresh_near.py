"""A fresh near AR set: a whole new near dataset, made from a seed whose backgrounds no net was trained
on and no rule was tuned on, scored on every split and pooled per class. `data/near4k`'s test split
holds 4 backgrounds (400 images), and every acting-path rule since session 12 was checked against it;
a figure on 40 unseen backgrounds says how far that one generalises.

Usage: python bench/fresh_near.py [--scenes 2000] [--seed 24] [--capture 40] [--checkpoint PATH]
       [--data DIR] [--tag NAME] [--workers 2] [--resume]
Dataset: `teachcell dataset generate --objects buttons --capture 40 --distance near --n SCENES --seed
SEED` (parts within +-16 cm of the marker, as data/near4k), made under DATA (default
data/near_fresh_SEED), kept when already complete. Scored: `teachcell eval` on each of its splits (all
backgrounds unseen), the acting poses' per-class ADD-S, AD-S and AP pooled over the splits by instance
count, then averaged over the classes as `teachcell eval` does. `--resume` keeps the splits already
scored with the same checkpoint. Scoring the default 2,000 images took 40-52 min on two cores beside
another bench (sessions 33-34), about 1 s an image; making them is extra where the set is not on disk.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import ar_dataset, machine, parser, write_json  # noqa: E402

SPLITS = ("train", "val", "test")


KEYS = ("adds_correct", "ads_mm", "ap")


def pooled(per_split: dict[str, dict]) -> dict:
    """Each class's acting figures over all splits, weighted by its instances in each, and their mean
    over the classes: {"per_class": {name: {adds_correct, ads_mm, ap, n}}, "average": {...}}. A figure
    a split could not give (AD-S of a class it never detected: nan) is left out of the weighting, and a
    class with none out of the mean, as `teachcell eval`'s average skips it."""
    rows: dict[str, list[dict]] = {}
    for metrics in per_split.values():
        for name, row in metrics["edges"]["per_class"].items():
            rows.setdefault(name, []).append(row)

    def weighted(of: list[dict], key: str) -> float:
        given = [(r[key], r["n"]) for r in of if r["n"] and r[key] is not None and np.isfinite(r[key])]
        return sum(v * n for v, n in given) / sum(n for _, n in given) if given else float("nan")

    per_class = {
        name: {key: weighted(of, key) for key in KEYS} | {"n": sum(r["n"] for r in of)}
        for name, of in rows.items()
        if any(r["n"] for r in of)
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a figure no class has: nan
        average = {key: float(np.nanmean([r[key] for r in per_class.values()])) for key in KEYS}
    return {"per_class": per_class, "average": average}


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=2000, workers=2)
    p.add_argument("--seed", type=int, default=24, help="dataset seed: its backgrounds too (default 24)")
    p.add_argument("--capture", type=int, default=40, help="background photos (default 40)")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped checkpoint")
    p.add_argument("--data", type=Path, default=None, help="dataset folder (default data/near_fresh_SEED)")
    p.add_argument("--tag", default="", help="suffix of the results file: fresh_near_TAG.json")
    args = p.parse_args()
    from perception.posenet.evaluate import evaluate
    from perception.posenet.plugin import default_checkpoint
    from perception.posenet.predict import Predictor

    checkpoint = args.checkpoint or default_checkpoint()
    if checkpoint is None:
        raise SystemExit("fresh_near: no checkpoint given and none shipped (perception/posenet/checkpoints)")
    data = args.data or Path(f"data/near_fresh_{args.seed}")
    summary = ar_dataset(
        data, args.scenes, args.seed, args.capture, distance="near", region="marker", workers=args.workers
    )
    predictor = Predictor(checkpoint)
    per_split = {}
    for split in SPLITS:
        out = data / "scored" / (args.tag or "shipped") / split
        done = out / "metrics.json"
        kept = json.loads(done.read_text()) if args.resume and done.exists() else {}
        if kept.get("checkpoint") != str(checkpoint):
            evaluate(data, checkpoint, out, split=split, overlays=0, predictor=predictor)
            kept = json.loads(done.read_text())  # as written: numbers cleaned for JSON
        per_split[split] = kept
    result = pooled(per_split)
    images = {split: m["images"] for split, m in per_split.items()}
    report = {
        "acting": result,
        "per_split": {
            split: {
                "images": m["images"],
                "adds_correct": m["edges"]["average"]["adds_correct"],
                "acting_misses": m.get("acting_misses"),
            }
            for split, m in per_split.items()
        },
        "n": {"images": sum(images.values()), "backgrounds": summary.get("backgrounds")},
        "config": {
            "data": str(data),
            "seed": args.seed,
            "scenes": args.scenes,
            "capture": args.capture,
            "checkpoint": str(checkpoint),
            "labels": summary.get("labels"),
        },
        "machine": machine(),
    }
    name = f"fresh_near_{args.tag}.json" if args.tag else "fresh_near.json"
    write_json(args.out / name, report)
    avg = result["average"]
    print(
        f"fresh near ({sum(images.values())} images, seed {args.seed}): ADD-S {100 * avg['adds_correct']:.2f} %, "
        f"AD-S {avg['ads_mm']:.2f} mm, AP {avg['ap']:.3f}"
    )
    for cls, row in result["per_class"].items():
        print(f"  {cls:>15}: ADD-S {100 * row['adds_correct']:.2f} %  AD-S {row['ads_mm']:.2f} mm  (n={row['n']})")


if __name__ == "__main__":
    main()
