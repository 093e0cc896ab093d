"""How a button rests, told from the image: the support prior's rule (the network's tilt, the catalogue's
resting probabilities, the slot its ray passes) against edge verification of every resting hypothesis
(`perception.posenet.resting.verify_rest`), over a sweep of the margin an edge fit must win by.

Usage: python bench/rests.py --data DIR [--split val] [--scenes 400] [--workers 1] [--resume]
       [--checkpoint PATH]
`--scenes` images of the split (val to choose the margin, test to report it). For each button the
verification weighed, its true resting state (seated, upright or side, from the true pose) beside the
rule's choice and every hypothesis's mean edge distance; per margin the share chosen right and the
confusion; and for the buttons lying down, how often the chosen pose shows the face exactly when the
true pose does (what the face rule, `read_faces`, acts on). Writes `bench/results/rests_SPLIT.json`
and `rests_SPLIT_example.png` (the first image where a lying button was laid down right).
About 2 minutes for 400 images with two workers on two cores.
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

        from perception.posenet.resting import table_poses
        from perception.refine import EdgeAligner

        if "frames" not in _CACHE:
            from perception.posenet.data import class_info, read_split
            from perception.posenet.predict import Predictor

            worker_threads(self.workers)
            classes = class_info(self.data)
            _CACHE.update(frames=read_split(self.data, self.split, classes), predictor=Predictor(self.checkpoint))
        f, predictor = _CACHE["frames"][i], _CACHE["predictor"]
        rgb = cv2.cvtColor(cv2.imread(str(f.rgb_path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        dets, _ = predictor.predict(rgb, f.K, f.T_cam_table, roi_box=f.roi_box)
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
                seen = faces(name, T, e)
                entries.append({**e, "truth_label": name, "truth": true_rest(name, T), "face": seen})
        return {"seed": i, "entries": entries}


def picture(data: Path, split: str, checkpoint: str, index: int, path: Path) -> None:
    """One image where the verification laid a button down: the prior's poses beside the acting ones
    (verified, face read), true boxes in green, cropped to the parts, upscaled 2x."""
    import cv2

    from perception.posenet.data import class_info, read_split
    from perception.posenet.predict import PoseDetection, Predictor, draw_detections, model_sizes
    from perception.posenet.resting import read_faces, table_poses
    from perception.refine import EdgeAligner

    predictor = Predictor(checkpoint)
    f = read_split(data, split, class_info(data))[index]
    rgb = cv2.cvtColor(cv2.imread(str(f.rgb_path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    dets, _ = predictor.predict(rgb, f.K, f.T_cam_table, roi_box=f.roi_box)
    dets = [d for d in dets if d.score >= predictor.preset.score_threshold]
    names = list(predictor.classes.names)
    sizes = model_sizes(names)
    truth = [(names[g.cls], np.r_[np.c_[g.R, g.t], [[0, 0, 0, 1]]]) for g in f.instances]
    _, rule = table_poses(predictor, dets, f.T_cam_table)
    labels, acting = table_poses(predictor, dets, f.T_cam_table, aligner=EdgeAligner(rgb, f.K, f.T_cam_table))
    labels, acting = read_faces(labels, acting, f.T_cam_table, image=rgb, K=f.K, scores=[d.score for d in dets])
    panels = []
    views = (
        ("network + support prior", [d.label for d in dets], rule),
        ("+ edges, rests verified, faces read", labels, acting),
    )
    for title, lbs, poses in views:
        shown = [
            PoseDetection(lb, d.score, d.box, (f.T_cam_table @ T)[:3, :3], (f.T_cam_table @ T)[:3, 3])
            for lb, d, T in zip(lbs, dets, poses, strict=True)
            if lb is not None
        ]
        img = draw_detections(rgb, f.K, shown, sizes, truth=truth)
        boxes = np.array([d.box for d in dets])
        x0, y0 = np.maximum(boxes[:, :2].min(0) - 30, 0).astype(int)
        x1, y1 = np.minimum(boxes[:, 2:].max(0) + 30, [rgb.shape[1], rgb.shape[0]]).astype(int)
        crop = cv2.resize(img[y0:y1, x0:x1], None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
        cv2.putText(crop, title, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2, cv2.LINE_AA)
        panels.append(crop)
    out = cv2.cvtColor(np.hstack(panels), cv2.COLOR_RGB2BGR)
    tmp = path.with_name(f".{path.name}.tmp.png")
    cv2.imwrite(str(tmp), out)
    tmp.replace(path)


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=400)
    p.add_argument("--data", type=Path, required=True, help="AR dataset (BOP) with a val and test split")
    p.add_argument("--split", default="val", help="split to score (val: choose the margin; test: report)")
    p.add_argument("--checkpoint", help="posenet checkpoint (default: the shipped one)")
    args = p.parse_args()
    from perception.posenet.data import class_info, read_split
    from perception.posenet.plugin import default_checkpoint
    from perception.posenet.resting import REST_BOX_WEIGHT_PX, REST_MARGIN_PX, rest_choice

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
    # the face rule's input: whether the chosen pose shows the face where the true pose does
    face = [e["face"] for e in entries if e["truth"] == "side"]
    agree = sum(a == b for a, b in face)
    print(f"lying buttons: face seen at the chosen pose as at the true one in {agree}/{len(face)}")
    result = {
        "benchmark": "rests",
        "face_agreement_lying": {"agree": agree, "of": len(face)},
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
    laid = [r["seed"] for r in recs if any(e["chosen"] == "side" and e["truth"] == "side" for e in r["entries"])]
    if laid:
        png = args.out / f"{name}_example.png"
        picture(args.data, args.split, checkpoint, laid[0], png)
        result["picture"] = str(png)
    write_json(args.out / f"{name}.json", result)
    print(f"wrote {args.out / (name + '.json')}")


if __name__ == "__main__":
    main()
