"""AR composites vs labelled full cell renders as training data, at the same compute (the thesis's first
open question), judged on held-out cell scenes seen through a real sensor.

Usage: python bench/ar_vs_renders.py --ar DIR --renders DIR [--samples 3200] [--epochs 1]
       [--init CHECKPOINT] [--tag NAME] [--runs runs/ar_vs_renders] [--scenes 30] [--workers 1] [--resume]
Each arm trains the `lite` preset from the same pretrained start with the same optimiser and patience
for the same number of samples (`bench/common.py:train_arm`), so each checkpoint has seen as many
images. With `--init` both arms are fine-tuned from that checkpoint instead (under RUNS/ARM_from_STEM)
and the start is scored beside them as arm `start`: one epoch from ImageNet says which set teaches
faster, a fine-tune of the trained cell net says what either adds to a net that already works.
Both are then scored by `bench/posenet.py`'s held-out cell scenes (seeds 5000 + i, noise, blur
and a distorting lens) and on each dataset's held-out images (AR: the test split, backgrounds unseen;
renders: the validation scenes; `--val-images` of each), so each gap reads both ways. A finished arm
(`RUN/model.pt` and `RUN/arm.json` with the same settings) is not trained again. About 2 x 10 + 6
minutes for the defaults on two cores; with `--init` and `--workers 2`, 37 (session 28: two arms of 11-13
minutes' training and tilt calibration, three nets scored).
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import (  # noqa: E402
    check_init,
    fine_tune_options,
    machine,
    parser,
    run_scenes,
    start_net,
    train_arm,
    write_json,
)
from bench.posenet import Work, cell_summary  # noqa: E402


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=30)
    p.add_argument("--ar", type=Path, required=True, help="AR dataset (teachcell dataset generate)")
    p.add_argument("--renders", type=Path, required=True, help="render dataset (teachcell dataset renders)")
    p.add_argument("--samples", type=int, default=3200, help="training samples per epoch (default 3200)")
    p.add_argument("--epochs", type=int, default=1, help="epochs per arm (default 1)")
    p.add_argument("--runs", type=Path, default=Path("runs/ar_vs_renders"))
    p.add_argument("--val-images", type=int, default=200)
    fine_tune_options(p)
    args = p.parse_args()
    check_init(args, "ar_vs_renders")
    from perception.posenet.evaluate import VARIANTS, _clean, evaluate

    arms = {"ar": args.ar, "renders": args.renders}
    nets: dict[str, tuple[Path, dict]] = {}
    for arm, data in arms.items():
        run = args.runs / (arm if args.init is None else f"{arm}_from_{args.init.stem}")
        settings = train_arm(data, run, args.samples, args.epochs, init=args.init)
        history = json.loads((run / "history.json").read_text())
        nets[arm] = (run / "model.pt", settings | {"val_loss": min(h["val_loss"] for h in history)})
    if args.init is not None:
        nets["start"] = start_net(args.init)
    name = f"ar_vs_renders_{args.tag}" if args.tag else "ar_vs_renders"
    result: dict = {"benchmark": "ar_vs_renders", "machine": machine(), "arms": {}}
    for arm, (path, training) in nets.items():
        checkpoint = str(path)
        work = Work(checkpoint, True, args.workers)
        recs = run_scenes(f"{name}_{arm}", work, range(args.scenes), args.workers, args.resume, args.out)
        entry = {"training": training, "cell_scenes": cell_summary(recs, checkpoint, args.scenes, True)}
        with tempfile.TemporaryDirectory() as tmp:
            for other, odata in arms.items():
                split = "test" if (odata / "test").is_dir() else "val"  # AR: backgrounds unseen by both
                m = evaluate(odata, Path(checkpoint), Path(tmp) / other, split=split, limit=args.val_images, overlays=0)
                entry[f"{other}_held_out"] = {"split": split, "images": m["images"], **{k: m[k] for k in VARIANTS}}
        result["arms"][arm] = entry
    result["config"] = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    write_json(args.out / f"{name}.json", _clean(result))
    for arm, entry in result["arms"].items():
        for where in ("cell_scenes", "ar_held_out", "renders_held_out"):
            for key in ("raw", "edges"):
                a = entry[where][key]["average"]
                print(
                    f"{arm:8s} {where:12s} {key:5s}: AP {a['ap']:.3f}  AD-S {a['ads_mm']:.2f} mm  "
                    f"ADD-S {100 * a['adds_correct']:.1f} %"
                )
        print(f"{arm:8s} slot atoms F1 {entry['cell_scenes']['slot_atoms']['f1']:.3f}")
    print(f"wrote {args.out / f'{name}.json'}")


if __name__ == "__main__":
    main()
