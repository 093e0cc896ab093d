"""Decoys in training vs none: false positives on images holding objects the network never learned (the
thesis's second open question), at the same compute.

Usage: python bench/decoys.py --plain DIR --plain-run DIR [--decoy-data DIR] [--runs runs/decoys]
       [--images 200] [--scenes 300] [--workers 2] [--resume]
`--plain` is an AR dataset without decoys and `--plain-run` a net trained on it by `bench/common.py:
train_arm` (e.g. `bench/ar_vs_renders.py`'s AR arm). The decoy arm's dataset is the same generator, same
backgrounds, seed and region, with TRAIN_DECOYS placed and rendered but never labelled; it is made
(resumably) unless given, and its net trained with the plain run's settings (same samples). Both nets
are scored on a fresh AR test set (`--images`, its own captured backgrounds and seed) holding UNTRAINED
objects, none of them among the decoys, and on the plain dataset's test split: AP, ADD-S and false
positives per image at the score the robot acts on. `--scenes`, `--workers` and `--resume` go to the
dataset generators (images and worker processes; a re-run goes on). About 25 minutes on two cores.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import ar_dataset, arm_parser, finish_arms, machine, score_arms, train_arm  # noqa: E402

TRAIN_DECOYS = "m6x30_hex,m8x50_socket"  # screws: a hex head and a long socket head
UNTRAINED = "m8x16_round,m8x25_socket,m4x40_countersunk"  # a button-like round head among them


def main() -> None:
    doc = __doc__.splitlines()[0]
    args = arm_parser(doc, "plain", "AR dataset without decoys", "decoy", "runs/decoys").parse_args()
    plain = json.loads((args.plain / "dataset.json").read_text())
    cfg = plain["config"]
    capture = int(plain["backgrounds"])
    decoy_data = args.decoy_data or args.runs / "decoy_data"
    ar_dataset(decoy_data, plain["images"], cfg["seed"], capture, decoys=TRAIN_DECOYS, workers=args.workers)
    untrained = args.runs / "untrained_test"
    # its own ten backgrounds, nine of them in the test split (one must be val)
    ar_dataset(untrained, args.scenes, cfg["seed"] + 1000, 10, decoys=UNTRAINED, workers=args.workers, split=(0, 0, 1))
    arms = {"no decoys": args.plain_run, "decoys": args.runs / "decoys"}
    settings = json.loads((args.plain_run / "arm.json").read_text())
    train_arm(decoy_data, arms["decoys"], settings["samples"], settings["epochs"])
    result: dict = {"benchmark": "decoys", "machine": machine(), "train_decoys": TRAIN_DECOYS, "untrained": UNTRAINED}
    tests = {"untrained_objects": untrained, "plain_test": args.plain}
    result["arms"] = score_arms(arms, tests, args.images)
    finish_arms(result, args, "decoys", tests)


if __name__ == "__main__":
    main()
