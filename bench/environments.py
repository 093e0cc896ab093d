"""Backgrounds from one environment vs several (the thesis's open question), at the same compute, judged on
photos from rooms neither net has seen.

Usage: python bench/environments.py --one DIR (--one-run DIR | --init CHECKPOINT [--samples 3200] [--epochs 1])
       [--several-data DIR] [--runs runs/environments] [--scenes 300] [--images 200] [--tag NAME]
       [--workers 2] [--resume]
`--one` is an AR dataset whose backgrounds all come from the cell as built (environment 0, e.g.
`data/cell4k`) and `--one-run` a net trained on it by `bench/common.py:train_arm`; or, with `--init`,
both arms are fine-tuned from that checkpoint and it is scored beside them. The other arm's
dataset is the same generator, seed, region and number of photos, the photos shared out over
environments 0-3 (`app/environments.py`: other table tops and light); its net is trained with the same
settings. Both are scored on a fresh AR test set (`--scenes` images) whose photos come from environments
10-12, and on the one-environment dataset's test split. About 20 minutes on two cores; with `--init`,
about 70 (session 25: 5 minutes making the datasets, 22-31 an arm-epoch of training and tilt
calibration, 8 of scoring the three nets).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import ar_dataset, arm_parser, comparison_nets, finish_arms, machine, score_arms  # noqa: E402

SEVERAL = (0, 1, 2, 3)
UNSEEN = (10, 11, 12)


def main() -> None:
    doc = __doc__.splitlines()[0]
    args = arm_parser(doc, "one", "AR dataset from environment 0 only", "several", "runs/environments").parse_args()
    one = json.loads((args.one / "dataset.json").read_text())
    cfg = one["config"]
    several = args.several_data or args.runs / "several_data"
    ar_dataset(several, one["images"], cfg["seed"], int(one["backgrounds"]), workers=args.workers, environments=SEVERAL)
    unseen = args.runs / "unseen_test"
    ar_dataset(unseen, args.scenes, cfg["seed"] + 2000, 15, workers=args.workers, split=(0, 0, 1), environments=UNSEEN)
    nets = comparison_nets(args, ("one", "one", args.one), ("several", "several", several), "environments")
    result: dict = {"benchmark": "environments", "machine": machine(), "several": SEVERAL, "unseen": UNSEEN, "arms": {}}
    tests = {"unseen_rooms": unseen, "cell_room_test": args.one}
    result["arms"] = score_arms(nets, tests, args.images)
    finish_arms(result, args, "environments", tests)


if __name__ == "__main__":
    main()
