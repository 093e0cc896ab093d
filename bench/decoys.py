"""Decoys in training vs none: false positives on images holding objects the network never learned (the
thesis's second open question), at the same compute.

Usage: python bench/decoys.py --plain DIR (--plain-run DIR | --init CHECKPOINT [--samples 3200] [--epochs 1])
       [--train-decoys screws|shapes] [--decoy-data DIR] [--runs runs/decoys] [--images 200] [--tag NAME]
       [--scenes 300] [--workers 2] [--resume]
`--plain` is an AR dataset without decoys and `--plain-run` a net trained on it by `bench/common.py:
train_arm` (e.g. `bench/ar_vs_renders.py`'s AR arm); or, with `--init`, both arms are fine-tuned from
that checkpoint and it is scored beside them (`bench/common.py:comparison_nets`): the cell net
(`perception/posenet/checkpoints/cell_lite.pt`, trained on `data/cell4k`, which has no decoys) asks
what decoys added to a net that already finds the parts. The decoy arm's dataset is the same generator,
same backgrounds, seed and region, with TRAIN_DECOYS (screws; `--train-decoys shapes`: TRAIN_SHAPES,
part-shaped objects in other colours and sizes, under RUNS/shape_decoy_*) placed and rendered but never
labelled; it is made (resumably) unless given, and its net trained with the plain run's settings (same
samples). Both nets are scored on two fresh AR test sets (`--images` each, their own captured
backgrounds and seeds) holding objects no net was trained on, none of them among the decoys:
UNTRAINED_SCREWS, and LOOKALIKES (shaped like our parts, two of them in a part's colour, added to a user
catalogue under RUNS/objects); and on the plain dataset's test split: AP, ADD-S and false positives per
image at the score the robot acts on, and what each false positive was taken for.
`--scenes`, `--workers` and `--resume` go to the dataset generators (images and worker processes; a re-
run goes on). About 25 minutes on two cores; with `--init`, 50-90 (session 24: 32 minutes an arm-epoch
of training and tilt calibration beside other work, 13 of scoring the three nets; session 26, `--train-
decoys shapes` alone on the machine: 47 in all).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import ar_dataset, arm_parser, comparison_nets, finish_arms, machine, score_arms  # noqa: E402

TRAIN_DECOYS = "m6x30_hex,m8x50_socket"  # screws: a hex head and a long socket head
# `--train-decoys shapes`: unlabelled objects shaped like our parts, in colours neither a part nor a
# test look-alike has, and of other sizes: does a net shown them learn that an outline is not a part?
TRAIN_SHAPES = {
    "cup_green": ("cylinder", (0.016, 0.02), (0.2, 0.65, 0.3, 1.0), "z"),
    "disc_white": ("cylinder", (0.023, 0.01), (0.92, 0.92, 0.9, 1.0), "z"),
    "block_purple": ("box", (0.13, 0.045, 0.016), (0.5, 0.22, 0.6, 1.0), "none"),
}
UNTRAINED_SCREWS = "m8x16_round,m8x25_socket,m4x40_countersunk"  # a button-like round head among them
# untrained objects shaped like our parts (user objects, made here): a blue cap the size of a small
# button's head; a puck the size of the safety button's head in its yellow, with no design on its face;
# a plate a little smaller than board2 in nearly the boards' grey, without holes
LOOKALIKES = {
    "cap_blue": ("cylinder", (0.014, 0.022), (0.15, 0.3, 0.8, 1.0), "z"),
    "puck_yellow": ("cylinder", (0.02, 0.014), (0.9, 0.75, 0.1, 1.0), "z"),
    "plate_grey": ("box", (0.09, 0.05, 0.012), (0.6, 0.6, 0.62, 1.0), "none"),
}


def lookalike_objects(folder: Path, shapes: dict = LOOKALIKES) -> str:
    """Add `shapes` (name -> kind, size, rgba, symmetry) to a user catalogue in `folder` (each made once)
    and point the catalogue there; returns them as a `--decoys` list."""
    import os

    import trimesh

    from domains import user_objects

    folder.mkdir(parents=True, exist_ok=True)
    os.environ["TEACHCELL_OBJECTS"] = str(folder.resolve())
    for name, (kind, size, rgba, symmetry) in shapes.items():
        if user_objects.load(name) is None:
            if kind == "cylinder":
                mesh = trimesh.creation.cylinder(radius=size[0], height=size[1], sections=48)
            else:
                mesh = trimesh.creation.box(size)
            path = folder / f"{name}.stl"
            mesh.export(path)
            user_objects.add_object(name, path, "m", symmetry=symmetry, rgba=rgba)
    return ",".join(shapes)


def main() -> None:
    doc = __doc__.splitlines()[0]
    p = arm_parser(doc, "plain", "AR dataset without decoys", "decoy", "runs/decoys")
    p.add_argument(
        "--train-decoys",
        choices=("screws", "shapes"),
        default="screws",
        help="the decoy arm's unlabelled objects: TRAIN_DECOYS screws (default) or TRAIN_SHAPES",
    )
    args = p.parse_args()
    plain = json.loads((args.plain / "dataset.json").read_text())
    cfg = plain["config"]
    capture = int(plain["backgrounds"])
    if args.train_decoys == "screws":
        variant, train_decoys = "decoy", TRAIN_DECOYS
    else:  # its own dataset and run folders, so the screws arm is kept beside it
        variant, train_decoys = "shape_decoy", lookalike_objects(args.runs / "objects", TRAIN_SHAPES)
    decoy_data = args.decoy_data or args.runs / f"{variant}_data"
    ar_dataset(decoy_data, plain["images"], cfg["seed"], capture, decoys=train_decoys, workers=args.workers)
    # two test sets, each from its own ten backgrounds, nine of them in the test split (one must be val)
    tests = {}
    for i, (what, decoys) in enumerate(
        (("screws", UNTRAINED_SCREWS), ("lookalikes", lookalike_objects(args.runs / "objects")))
    ):
        tests[f"untrained_{what}"] = args.runs / f"untrained_{what}"
        ar_dataset(
            tests[f"untrained_{what}"],
            args.scenes,
            cfg["seed"] + 1000 + i,
            10,
            decoys=decoys,
            workers=args.workers,
            split=(0, 0, 1),
        )
    tests["plain_test"] = args.plain
    label = "decoys" if args.train_decoys == "screws" else "shape decoys"
    nets = comparison_nets(args, ("plain", "no decoys", args.plain), (variant, label, decoy_data), "decoys")
    result: dict = {
        "benchmark": "decoys",
        "machine": machine(),
        "train_decoys": train_decoys,
        "untrained": {"screws": UNTRAINED_SCREWS, "lookalikes": {k: v[:3] for k, v in LOOKALIKES.items()}},
    }
    result["arms"] = score_arms(nets, tests, args.images)
    finish_arms(result, args, "decoys", tests)


if __name__ == "__main__":
    main()
