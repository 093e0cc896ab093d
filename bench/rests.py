"""How a button rests, told from the image: the support prior's rule (the network's tilt, the catalogue's
resting probabilities, the slot its ray passes) against edge verification of every resting hypothesis
(`perception.posenet.plugin.verify_rest`), over a sweep of the margin an edge fit must win by.

Usage: python bench/rests.py --data DIR [--split val] [--scenes 400] [--workers 1] [--resume]
       [--checkpoint PATH]
`--scenes` images of the split (val to choose the margin, test to report it). For each button the
verification weighed, its true resting state (seated, upright or side, from the true pose) beside the
rule's choice and every hypothesis's mean edge distance; per margin the share chosen right and the
confusion. Writes `bench/results/rests_SPLIT.json`. About 4 minutes for 400 images on two cores.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench.common import machine, parser, run_scenes, worker_threads, write_json  # noqa: E402

MARGINS_PX = (float("inf"), 1.0, 0.8, 0.65, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0)
MATCH_M = 0.03
_CACHE: dict = {}


def true_rest(name: str, T_table_obj: np.ndarray) -> str:
    """seated / upright / side from a true pose: upright ones standing higher than on the table sit in a slot."""
    from domains.buttons.catalogue import BUTTONS

    spec = BUTTONS["red_button" if name == "unknown_button" else name]
    tilt = np.degrees(np.arccos(np.clip(T_table_obj[2, 2], -1, 1)))
    if tilt > 20:
        return "side"
    return "upright" if T_table_obj[2, 3] < spec.height / 2 + 0.005 else "seated"


def faces(name: str, T_table_true: np.ndarray, entry: dict) -> list[bool]:
    """[face seen at the true pose, face seen at the chosen pose] (the thesis's angle rule)."""
    from domains.buttons.catalogue import BUTTONS
    from perception.visibility import face_visible

    spec = BUTTONS["red_button" if name == "unknown_button" else name]
    T_cam_table = np.array(entry["camera"])
    return [face_visible(T_cam_table @ T, spec.face_centre) for T in (T_table_true, np.array(entry["pose"]))]


class Work:
    def __init__(self, data: Path, split: str, checkpoint: str, workers: int):
        self.data, self.split, self.checkpoint, self.workers = Path(data), split, checkpoint, workers

    def __call__(self, i: int) -> dict:
        import cv2

        from perception.posenet.plugin import table_poses
        from perception.refine import EdgeAligner

        if "frames" not in _CACHE:
            from perception.posenet.data import class_info, read_split
            from perception.posenet.predict import Predictor

            worker_threads(self.workers)
            classes = class_info(self.data)
            _CACHE.update(frames=read_split(self.data, self.split, classes), predictor=Predictor(self.checkpoint))
        f, predictor = _CACHE["frames"][i], _CACHE["predictor"]
        rgb = cv2.cvtColor(cv2.imread(str(f.rgb_path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        dets, _ = predictor.predict(rgb, f.K, f.T_cam_table)
        aligner = EdgeAligner(rgb, f.K, f.T_cam_table)
        table_poses(predictor, dets, f.T_cam_table, aligner=aligner)
        T_table_cam = np.linalg.inv(f.T_cam_table)
        names = predictor.classes.names
        truth = []
        for g in f.instances:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = g.R, g.t
            T = T_table_cam @ T
            if names[g.cls] not in ("board2", "board3"):
                truth.append((names[g.cls], T))
        entries = []
        for e in aligner.log:
            if "rests_px" not in e:
                continue
            e["camera"] = f.T_cam_table.tolist()
            near = [(np.linalg.norm(np.subtract(e["at"][:2], T[:2, 3])), n, T) for n, T in truth]
            near = [x for x in near if x[0] < MATCH_M]
            if near:
                _, name, T = min(near, key=lambda x: x[0])
                entries.append({**e, "truth_label": name, "truth": true_rest(name, T), "face": faces(name, T, e)})
        return {"seed": i, "entries": entries}


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=400)
    p.add_argument("--data", type=Path, required=True, help="AR dataset (BOP) with a val and test split")
    p.add_argument("--split", default="val", help="split to score (val: choose the margin; test: report)")
    p.add_argument("--checkpoint", help="posenet checkpoint (default: the shipped one)")
    args = p.parse_args()
    from perception.posenet.data import class_info, read_split
    from perception.posenet.plugin import REST_BOX_WEIGHT_PX, REST_MARGIN_PX, default_checkpoint, rest_choice

    checkpoint = str(args.checkpoint or default_checkpoint() or "")
    if not checkpoint:
        raise SystemExit("bench/rests.py: no checkpoint shipped; pass --checkpoint PATH")
    n = min(args.scenes, len(read_split(args.data, args.split, class_info(args.data))))
    name = f"rests_{args.split}"
    recs = run_scenes(
        name, Work(args.data, args.split, checkpoint, args.workers), range(n), args.workers, args.resume, args.out
    )
    entries = [e for r in recs for e in r["entries"]]
    truths = sorted({e["truth"] for e in entries})
    sweep = {}
    for m in MARGINS_PX:
        picks = [rest_choice(e["rests_px"], e["box_iou"], e["rule"], m) for e in entries]
        confusion = {t: {} for t in truths}
        for e, c in zip(entries, picks, strict=True):
            confusion[e["truth"]][c] = confusion[e["truth"]].get(c, 0) + 1
        right = sum(c == e["truth"] for e, c in zip(entries, picks, strict=True))
        key = "rule only" if m == float("inf") else f"{m:g}"
        sweep[key] = {"right": right, "share": right / max(1, len(entries)), "confusion": confusion}
        print(f"margin {key:>9}: {right}/{len(entries)} right  {confusion}")
    result = {
        "benchmark": "rests",
        "N_images": len(recs),
        "N_buttons": len(entries),
        "truth_counts": {t: sum(e["truth"] == t for e in entries) for t in truths},
        "sweep": sweep,
        "shipped_margin_px": REST_MARGIN_PX,
        "box_weight_px": REST_BOX_WEIGHT_PX,
        "machine": machine(),
        "config": {
            "data": str(args.data),
            "split": args.split,
            "checkpoint": checkpoint,
            "scenes": args.scenes,
            "workers": args.workers,
        },
    }
    write_json(args.out / f"{name}.json", result)
    print(f"wrote {args.out / (name + '.json')}")


if __name__ == "__main__":
    main()
