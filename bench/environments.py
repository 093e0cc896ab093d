"""Backgrounds from one environment vs several (the thesis's open question), at the same compute, judged on
photos from rooms neither net has seen.

Usage: python bench/environments.py --one DIR --one-run DIR [--several-data DIR] [--runs runs/environments]
       [--scenes 300] [--images 200] [--workers 2] [--resume]
`--one` is an AR dataset whose backgrounds all come from the cell as built (environment 0, e.g.
`data/cell4k`) and `--one-run` a net trained on it by `bench/common.py:train_arm`. The other arm's
dataset is the same generator, seed, region and number of photos, the photos shared out over
environments 0-3 (`app/environments.py`: other table tops and light); its net is trained with the same
settings. Both are scored on a fresh AR test set (`--scenes` images) whose photos come from environments
10-12, and on the one-environment dataset's test split. About 20 minutes on two cores.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import ar_dataset, arm_parser, finish_arms, machine, score_arms, train_arm  # noqa: E402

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
    settings = json.loads((args.one_run / "arm.json").read_text())
    arms = {"one": args.one_run, "several": args.runs / "several"}
    train_arm(several, arms["several"], settings["samples"], settings["epochs"])
    result: dict = {"benchmark": "environments", "machine": machine(), "several": SEVERAL, "unseen": UNSEEN, "arms": {}}
    tests = {"unseen_rooms": unseen, "cell_room_test": args.one}
    result["arms"] = score_arms(arms, tests, args.images)
    finish_arms(result, args, "environments", tests)


if __name__ == "__main__":
    main()
