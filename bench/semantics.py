"""Semantic F1 table: the scene manager's "which button is in which slot" over a threshold sweep, CC and
AD-S, on the test split of an AR dataset with semantic ground truth (thesis Fig. 5.7 / 5.8, Table 5.4).

Usage: python bench/semantics.py --data DIR [--scenes 400] [--workers 1] [--resume] [--checkpoint PATH]
       [--noise-mm 3]
Rows: posenet with the support prior and edge alignment (what the plugin acts on), posenet with the
prior alone (the same network output, so the network runs once an image), and the dataset's true
poses with seeded `--noise-mm` noise (the scene manager's own ceiling). `--scenes` is the number of
test images. Per-image detections are kept in `semantics.partial.jsonl`, so `--resume` only sweeps
again. Writes `bench/results/semantics.json` and one precision-recall PNG per row beside it. About
2 minutes for 400 images on two cores; the AD-S / CC time ratio wants the CPU to itself.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench.common import machine, parser, run_scenes, worker_threads, write_json  # noqa: E402

ROWS = {
    "posenet, prior + edges": "posenet_edges",
    "posenet, prior only": "posenet_prior",
    "truth + noise": "truth_noise",
}
THESIS = {"ButtonPose": {"cc": 0.9255, "ads": 0.9369}, "cell F1 (thesis best)": 0.976, "ads_cc_time_ratio": 112.0}
_CACHE: dict = {}


class Work:
    """Detections of one test image for every row, as plain lists (JSON records, resumable)."""

    def __init__(self, data: Path, checkpoint: str, noise_mm: float, workers: int):
        self.data, self.checkpoint, self.noise_mm, self.workers = Path(data), checkpoint, noise_mm, workers

    def _load(self):
        if "frames" not in _CACHE:
            from perception.posenet.data import class_info, read_split
            from perception.posenet.predict import Predictor
            from perception.semantics import semantic_truth

            worker_threads(self.workers)
            classes = class_info(self.data)
            frames = read_split(self.data, "test", classes)
            _CACHE.update(
                frames=frames,
                names=classes.names,
                semantic=semantic_truth(self.data, frames),
                predictor=Predictor(self.checkpoint),
            )
        return _CACHE

    def __call__(self, i: int) -> dict:
        from perception.semantics import network_located, truth_located

        c = self._load()
        f = c["frames"][i]
        net = network_located(c["predictor"], f, ("edges", "prior"))
        noisy = truth_located(f, c["names"], self.noise_mm, np.random.default_rng([7, i]))
        rows = dict(zip(ROWS, (net["edges"], net["prior"], noisy), strict=True))
        plain = {
            r: [[label, float(score), np.asarray(T).tolist()] for label, score, T in loc] for r, loc in rows.items()
        }
        return {"seed": i, "slots": c["semantic"][f.rgb_path.parent.parent][str(f.im)]["slots"], "rows": plain}


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=400)
    p.add_argument("--data", type=Path, required=True, help="AR dataset with scene_semantic_gt.json (its test split)")
    p.add_argument("--checkpoint", help="posenet checkpoint (default: the shipped one)")
    p.add_argument("--noise-mm", type=float, default=3.0, help="noise on the true poses of the last row (mm)")
    args = p.parse_args()
    from perception.posenet.data import class_info, read_split
    from perception.posenet.plugin import default_checkpoint, name_detections
    from perception.semantics import INVENTORY, SemanticImage, plot, sweep

    checkpoint = str(args.checkpoint or default_checkpoint() or "")
    if not checkpoint:
        raise SystemExit("bench/semantics.py: no checkpoint shipped; pass --checkpoint PATH")
    n = min(args.scenes, len(read_split(args.data, "test", class_info(args.data))))
    work = Work(args.data, checkpoint, args.noise_mm, args.workers)
    recs = run_scenes("semantics", work, range(n), args.workers, args.resume, args.out)
    result: dict = {"benchmark": "semantics", "N_images": len(recs), "machine": machine(), "rows": {}}
    for row in ROWS:
        images = [
            SemanticImage(name_detections([(lb, s, np.array(T)) for lb, s, T in r["rows"][row]], INVENTORY), r["slots"])
            for r in recs
        ]
        swept = sweep(images)
        stem = f"semantics_pr_{ROWS[row]}"
        plot(swept, args.out / f"{stem}.png", f"button in slot: {row}, {len(images)} images")
        result["rows"][row] = {
            "cc": swept["cc"]["best"],
            "ads": swept["ads"]["best"],
            "ads_cc_time_ratio": swept["ads_cc_time_ratio"],
            "sweep_s": {
                "cc": swept["cc"]["sweep_s"],
                "ads": swept["ads"]["sweep_s"],
                "ads_setup": swept["ads_setup_s"],
            },
            "curves": {m: {k: swept[m][k] for k in ("precision", "recall", "f1")} for m in ("cc", "ads")},
            "plot": str(args.out / f"{stem}.png"),
        }
        b = result["rows"][row]
        print(
            f"{row:<24} CC F1 {b['cc']['f1']:.4f} at {b['cc']['threshold_mm']:.0f} mm   "
            f"AD-S F1 {b['ads']['f1']:.4f} at {b['ads']['threshold_mm']:.0f} mm   "
            f"AD-S/CC time {b['ads_cc_time_ratio']:.1f}x"
        )
    result["thresholds_mm"] = swept["thresholds_mm"]
    result["thesis"] = THESIS
    result["config"] = {
        "data": str(args.data),
        "split": "test",
        "checkpoint": checkpoint,
        "noise_mm": args.noise_mm,
        "scenes": args.scenes,
        "workers": args.workers,
    }
    write_json(args.out / "semantics.json", result)
    print(f"wrote {args.out / 'semantics.json'}")


if __name__ == "__main__":
    main()
