"""The thesis's dataset table: ScrewDataset (fully rendered, domain randomised) vs ScrewPose (AR) vs
ButtonPose (AR), each net trained on its own data at the same compute and scored on its own test split.

Usage: python bench/screws.py --buttons DIR [--distance near] [--region marker] [--runs runs/screws]
       [--images 200] [--samples 3200] [--scenes 4000] [--workers 2] [--resume]
- ScrewDataset: `teachcell dataset generate --objects m6x30_hex --mode dr --capture 40`: the M6x30 screw
  free in 6D, 0.25-0.6 m in front of the camera, over 40 random-shape backgrounds (no table).
- ScrewPose: `--objects screws --capture N --distance near --region marker`: M6x30, M8x16, M8x25, M8x50
  on the photographed cell table, the M4x40 rendered as an unlabelled decoy, as the thesis's; photos
  taken with the ButtonPose set's seed and number, so both AR sets share their backgrounds.
- ButtonPose: `--buttons`, an AR dataset of the buttons taken at that distance (e.g. the near set of
  bench/near_far.py, runs/near_far/data_near: 22-34 cm, parts within +-16 cm of the marker).
One network for all three, `lite_frame` (the `lite` network on the whole frame: the rendered screws have
no table whose region could be cropped), from the ImageNet Lite0 start, one epoch of 3,200 samples each
(`bench/common.py:train_arm`). Figures are the network's own poses (`raw`): the support prior and the
edge alignment assume parts on a table, which the domain-randomised screws are not. `--scenes`: images
per generated dataset; `--workers` the generators' processes; `--resume` keeps finished datasets and
arms (a killed one goes on). About 50 minutes on two cores.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import ar_dataset, machine, parser, score_arms, train_arm, write_json  # noqa: E402

PRESET = "lite_frame"
SAMPLES = 3200
SEED = 7
BACKGROUNDS = 40
THESIS = {  # REFERENCE.md: AP, AD-S (mm), ADD-S (%)
    "ScrewDataset": (0.9675, 11.49, 22.20),
    "ScrewPose": (0.9615, 2.427, 82.05),
    "ButtonPose": (0.9685, 2.76, 92.13),
}


def dr_dataset(out: Path, n: int, seed: int, backgrounds: int, workers: int) -> dict:
    """The domain-randomised M6x30 set (`--mode dr`); made, finished after a kill, or kept."""
    from perception.camera import AZURE_KINECT_1280x720
    from perception.dataset import DatasetConfig, generate, random_backgrounds

    done = out / "dataset.json"
    if done.exists() and json.loads(done.read_text()).get("images") == n:
        return json.loads(done.read_text())
    config = DatasetConfig(
        objects="m6x30_hex",
        n=n,
        seed=seed,
        mode="dr",
        source=f"domain-randomised: {backgrounds} random-shape backgrounds, objects free in 6D",
    )
    return generate(out, random_backgrounds(AZURE_KINECT_1280x720, backgrounds, seed), config, workers=workers)


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=4000, workers=2)
    p.add_argument("--buttons", type=Path, required=True, help="AR dataset of the buttons (ButtonPose)")
    p.add_argument("--distance", default="near", help="ScrewPose photos: near, far or cell (default near)")
    p.add_argument("--region", default="marker", help="ScrewPose placement: marker or cell (default marker)")
    p.add_argument("--runs", type=Path, default=Path("runs/screws"))
    p.add_argument("--images", type=int, default=200, help="test images scored per dataset (default 200)")
    p.add_argument("--samples", type=int, default=SAMPLES, help=f"training samples per arm (default {SAMPLES})")
    args = p.parse_args()
    from perception.posenet.evaluate import _clean

    data = {
        "ScrewDataset": args.runs / "screwdataset_data",
        "ScrewPose": args.runs / "screwpose_data",
        "ButtonPose": args.buttons,
    }
    dr_dataset(data["ScrewDataset"], args.scenes, SEED, BACKGROUNDS, args.workers)
    buttons = json.loads((args.buttons / "dataset.json").read_text())
    ar_dataset(
        data["ScrewPose"],
        args.scenes,
        buttons["config"]["seed"],
        int(buttons["backgrounds"]),
        args.distance,
        args.region,
        objects="screws",
        workers=args.workers,
    )
    result: dict = {"benchmark": "screws", "machine": machine(), "preset": PRESET, "arms": {}}
    for name, folder in data.items():
        run = args.runs / name.lower()
        training = train_arm(folder, run, args.samples, 1, PRESET)
        scored = score_arms({name: (run / "model.pt", training)}, {"own_test": folder}, args.images)[name]
        scored["thesis"] = dict(zip(("ap", "ads_mm", "adds_percent"), THESIS[name], strict=True))
        result["arms"][name] = scored
    result["config"] = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    result["config"].update(preset=PRESET, seed=SEED, backgrounds=BACKGROUNDS)
    write_json(args.out / "screws.json", _clean(result))
    for name, arm in result["arms"].items():
        raw, t = arm["own_test"]["raw"], arm["thesis"]
        ads = "n/a" if raw["ads_mm"] is None else f"{raw['ads_mm']:.2f}"
        print(
            f"{name:12s} AP {raw['ap']:.3f}  AD-S {ads} mm  ADD-S {raw['adds_correct'] * 100:.1f} %"
            f"   (thesis {t['ap']:.4f}, {t['ads_mm']} mm, {t['adds_percent']} %)"
        )
    print(f"wrote {args.out / 'screws.json'}")


if __name__ == "__main__":
    main()
