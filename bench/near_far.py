"""ButtonPose near vs far: backgrounds captured at about 28 cm and 49 cm from the marker (the thesis's two
setups), one net each at the same compute, each scored on both test splits.

Usage: python bench/near_far.py [--scenes 4000] [--capture 40] [--samples 3200] [--epochs 1]
       [--images 200] [--runs runs/near_far] [--init CHECKPOINT] [--tag NAME] [--workers 2] [--resume]
Datasets: `teachcell dataset generate --objects buttons --capture 40 --distance near|far --n 4000`, parts
within +-16 cm of the marker (the thesis's placement), split by background (`--scenes` images each,
made or finished under RUNS/). Nets: `bench/common.py:train_arm` (lite, pretrained start, `--epochs` of
`--samples`), or with `--init` both fine-tuned from one trained checkpoint: the cell net
(`perception/posenet/checkpoints/cell_lite.pt`, shipped beside the default one, which saw neither
set's backgrounds nor its placement) answers what a user holding a net for the cell gains from photos
taken near or far; the start itself is scored beside them (arm `start`). Scored:
AP, AD-S and ADD-S (raw, prior, edges = the acting path) on `--images` of each test split, whose
backgrounds neither net saw. Written to `near_far.json`, or `near_far_TAG.json` with `--tag`. About 35
minutes for the defaults on two cores; with `--init`, about 40 an epoch of each arm (session 23: 24
minutes of training and 8 of tilt calibration on the validation images).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import (  # noqa: E402
    ar_dataset,
    check_init,
    fine_tune_options,
    machine,
    parser,
    start_net,
    train_arm,
    write_json,
)

SEEDS = {"near": 21, "far": 22}


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=4000, workers=2)
    p.add_argument("--capture", type=int, default=40, help="background photos per distance (default 40)")
    p.add_argument("--samples", type=int, default=3200)
    p.add_argument("--epochs", type=int, default=1)
    p.add_argument("--images", type=int, default=200, help="test images scored per split (default 200)")
    p.add_argument("--runs", type=Path, default=Path("runs/near_far"))
    fine_tune_options(p)
    args = p.parse_args()
    check_init(args, "near_far")
    from perception.posenet.evaluate import VARIANTS, _clean, evaluate

    data = {}
    for d, seed in SEEDS.items():
        data[d] = args.runs / f"data_{d}"
        summary = ar_dataset(
            data[d], args.scenes, seed, args.capture, distance=d, region="marker", workers=args.workers
        )
        print(f"{d}: {summary['images_per_split']} images, marker error {summary['marker_pose_error_vs_truth']}")
    result: dict = {"benchmark": "near_far", "machine": machine(), "arms": {}}
    nets = {}  # arm -> (its checkpoint, how it was trained)
    for d in SEEDS:
        run = args.runs / f"net_{d}"
        nets[d] = (run / "model.pt", train_arm(data[d], run, args.samples, args.epochs, init=args.init))
    if args.init is not None:  # a fine-tune's start is scored too: what each set's photos added is the figure
        nets["start"] = start_net(args.init)
    with tempfile.TemporaryDirectory() as tmp:
        for d, (checkpoint, training) in nets.items():
            entry = {"training": training}
            for other in SEEDS:
                m = evaluate(data[other], checkpoint, Path(tmp) / d / other, limit=args.images, overlays=0)
                entry[f"{other}_test"] = {"images": m["images"], **{k: m[k]["average"] for k in VARIANTS}}
                entry[f"{other}_test"]["per_class_edges"] = m["edges"]["per_class"]
            result["arms"][d] = entry
    result["config"] = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    name = f"near_far_{args.tag}.json" if args.tag else "near_far.json"
    write_json(args.out / name, _clean(result))
    for d, entry in result["arms"].items():
        for other in SEEDS:
            e = entry[f"{other}_test"]
            print(
                f"net {d:5s} on {other:4s}: AP {e['raw']['ap']:.3f}  AD-S raw/edges {e['raw']['ads_mm']:.2f} / "
                f"{e['edges']['ads_mm']:.2f} mm  ADD-S edges {100 * e['edges']['adds_correct']:.1f} %"
            )
    print(f"wrote {args.out / name}")


if __name__ == "__main__":
    main()
