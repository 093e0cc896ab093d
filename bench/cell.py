"""Cell benchmark: physics rate, render time, IK time, and scripted pick-and-insert episodes.

Usage: python bench/cell.py [--scenes 20] [--workers 2] [--resume]
About 4 s a scene on one core of this machine (2 cores): the default 20 scenes take under a minute.
Each scene picks every upright button on the table and inserts it into a free slot, judged from
simulator truth; grasp stiffness and hole geometry are recorded beside the success rate.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import machine, parser, run_scenes, write_json  # noqa: E402


def episode(seed: int) -> dict:
    from app.cell import Cell
    from app.scene import random_scene
    from app.scripted import pick_and_insert
    from domains.buttons.catalogue import BOARDS

    scene = random_scene(seed, allow_side=False)
    t0 = time.perf_counter()
    with Cell(scene) as cell:
        build = time.perf_counter() - t0
        occupied = {p.slot for p in scene.placements if p.slot}
        free = [s for b in BOARDS.values() for s in b.slot_names if s not in occupied]
        trials = []
        for p in scene.placements:
            if p.slot is not None or not p.name.endswith("button") or not free:
                continue
            slot = free.pop(0)
            t = time.perf_counter()
            r = pick_and_insert(cell, p.name, slot)
            trials.append(
                {
                    "button": p.name,
                    "slot": slot,
                    "picked": r.picked,
                    "inserted": r.inserted,
                    "seat_mm": None if r.seat is None else r.seat.distance * 1000,
                    "tilt_deg": None if r.seat is None else float(np.degrees(r.seat.tilt)),
                    "wall_s": time.perf_counter() - t,
                    "sim_s": cell.sim_time,
                }
            )
    return {"seed": seed, "build_s": build, "trials": trials}


def micro() -> dict:
    from app.cell import Cell
    from app.scene import random_scene
    from domains import pose as P
    from skills.scripted import DOWN

    with Cell(random_scene(0)) as cell:
        n = 2400
        t = time.perf_counter()
        for _ in range(n):
            cell.step()
        steps_per_s = n / (time.perf_counter() - t)
        cell.render()
        t = time.perf_counter()
        for _ in range(5):
            cell.render()
        render_ms = (time.perf_counter() - t) / 5 * 1000
        rng = np.random.default_rng(0)
        targets = [
            P.make(
                (rng.uniform(0.3, 0.6), rng.uniform(-0.25, 0.25), rng.uniform(0.03, 0.2)),
                P.rot_z(rng.uniform(-np.pi, np.pi)) @ DOWN,
            )
            for _ in range(100)
        ]
        q = np.array([0.0, 0.3, 1.8, 0.0, 1.0, 0.0])
        t = time.perf_counter()
        for target in targets:
            cell.kin.solve(target, q, rng=rng)
        ik_ms = (time.perf_counter() - t) / len(targets) * 1000
    return {"sim_steps_per_s": steps_per_s, "render_ms_1280x720": render_ms, "ik_ms": ik_ms}


def main() -> None:
    args = parser(__doc__.splitlines()[0], scenes=20).parse_args()
    from domains.buttons.catalogue import HOLE_CHAMFER, HOLE_CLEARANCE
    from skills.gripper import GRASP_FORCE_LIMIT

    figures = micro()
    records = run_scenes("cell", episode, range(args.scenes), args.workers, args.resume, args.out)
    trials = [t for r in records for t in r["trials"]]
    picked = [t for t in trials if t["picked"]]
    summary = {
        "benchmark": "cell",
        "N_scenes": len(records),
        "N_episodes": len(trials),
        **figures,
        "pick_success": len(picked) / max(1, len(trials)),
        "insert_after_pick_success": sum(t["inserted"] for t in picked) / max(1, len(picked)),
        "episode_wall_s_mean": float(np.mean([t["wall_s"] for t in trials])) if trials else None,
        "seat_error_mm_mean": float(np.mean([t["seat_mm"] for t in picked])) if picked else None,
        "config": {
            "grasp_force_limit_N": GRASP_FORCE_LIMIT,
            "hole_radial_clearance_mm": HOLE_CLEARANCE * 1000,
            "hole_chamfer_mm": HOLE_CHAMFER * 1000,
            "seated_within": "1.5 mm, 3 deg",
            "scenes": "random_scene(seed, allow_side=False), seeds 0..N-1",
            "workers": args.workers,
        },
        "machine": machine(),
    }
    write_json(args.out / "cell.json", summary)
    for k, v in summary.items():
        if not isinstance(v, dict):
            print(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")


if __name__ == "__main__":
    main()
