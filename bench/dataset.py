"""Dataset benchmark: AR images per second at 1280 x 720, with the BOP files written.

Usage: python bench/dataset.py [--scenes 200] [--workers 2] [--resume]
`--scenes` is the number of images (one BOP image each), made from 10 backgrounds captured in the cell
(near). About 10 s for the default 200 images, 45 s for 1000, on this machine's two cores; the thesis's anchor,
BlenderProc, needs 1-4 s an image on a GPU.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import machine, parser, write_json  # noqa: E402


def main() -> None:
    args = parser(__doc__.splitlines()[0], scenes=200, workers=2).parse_args()
    from app.cell import Cell
    from app.scene import SceneSpec
    from perception.backgrounds import capture
    from perception.dataset import DatasetConfig, generate

    with Cell(SceneSpec(seed=0, placements=())) as cell:
        backgrounds, _ = capture(cell, 10, "near", seed=0)
    out = Path(tempfile.mkdtemp(prefix="teachcell-bench-dataset-"))
    try:
        config = DatasetConfig(n=args.scenes, seed=0)
        t0 = time.perf_counter()
        summary = generate(out, backgrounds, config, workers=args.workers)
        seconds = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    result = {
        "benchmark": "dataset",
        "N_images": args.scenes,
        "seconds": seconds,
        "images_per_s": args.scenes / seconds,
        "workers": args.workers,
        "goal_images_per_s": 20,
        "resolution": [backgrounds[0].intrinsics.width, backgrounds[0].intrinsics.height],
        "labels": summary["labels"],
        "placement": summary["placement"],
        "config": {
            "objects": "buttons",
            "backgrounds": "10 captured in the cell, near",
            "png": True,
            "resume": "n/a (timed from empty)",
        },
        "machine": machine(),
    }
    write_json(args.out / "dataset.json", result)
    print(f"{args.scenes} images in {seconds:.1f} s: {result['images_per_s']:.1f} images/s with {args.workers} workers")


if __name__ == "__main__":
    main()
