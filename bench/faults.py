"""Fault benchmark: one injected fault per episode, seeded; how often the loop recovers.

Usage: python bench/faults.py [--scenes 50] [--kinds jam drop nudge miss noise stick] [--workers 1] [--resume]
Each episode is an `insert_one` task (bench/solve.py) on oracle perception with one fault: jam@2,
drop@1, nudge@1 (5 cm), miss@2, noise@1 (3 mm / 3 deg). About 10 s an episode on one core here: the
default 5 x 50 episodes take about 45 minutes on one worker.
A drop is physically recoverable only when the part lands upright on the table (the taught skills pick
top-down); recovery is reported over all episodes and over the recoverable ones.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import machine, parser, run_scenes, write_json  # noqa: E402

FAULTS = {
    "jam": "jam@2",
    "drop": "drop@1",
    "nudge": "nudge@1",
    "miss": "miss@2",
    "noise": "noise@1:3",
    "stick": "stick@2",
}


class Episode:
    def __init__(self, jobs: dict[int, tuple[str, int]]):
        self.jobs = jobs

    def __call__(self, index: int) -> dict:
        from app.cell import Cell
        from app.faults import FaultInjector, parse_fault
        from app.judge import truth_state
        from app.solve import parse_goals, solve
        from bench.solve import make_task
        from domains import library
        from perception.oracle import OraclePerception

        kind, seed = self.jobs[index]
        scene, goals = make_task("insert_one", 500 + seed)
        faults = FaultInjector([parse_fault(FAULTS[kind])], seed=seed)
        with Cell(scene) as cell:
            report = solve(
                cell, library.load(), parse_goals(goals, scene.object_names), OraclePerception(), faults=faults
            )
            truth = truth_state(cell)
        button = goals[0].split("(")[1].split(",")[0]
        stranded = not report.success and not any(
            button in a and ("is_on_table" in a or "is_grasped" in a or "is_button_in_slot" in a)
            for a in map(str, truth)
        )
        return {
            "seed": index,
            "kind": kind,
            "scene_seed": 500 + seed,
            "fired": report.faults[0]["fired"],
            "detail": report.faults[0]["detail"],
            "success": report.success,
            "status": report.status,
            "replans": report.replans,
            "wall_s": report.wall_seconds,
            "recoverable": not stranded,  # the part is still somewhere the taught skills can take it from
        }


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=50)
    p.add_argument("--kinds", nargs="+", default=list(FAULTS), help=f"fault kinds (default {' '.join(FAULTS)})")
    args = p.parse_args()
    # record ids are stable per (kind, seed), so `--resume` can redo one kind and keep the others
    jobs = {list(FAULTS).index(k) * 10_000 + s: (k, s) for k in args.kinds for s in range(args.scenes)}
    records = run_scenes("faults", Episode(jobs), sorted(jobs), args.workers, args.resume, args.out)
    records = [r for r in records if r["seed"] in jobs]
    results = {}
    for kind in args.kinds:
        rs = [r for r in records if r["kind"] == kind]
        fired = [r for r in rs if r["fired"]]
        recoverable = [r for r in fired if r["recoverable"]]
        results[kind] = {
            "N": len(rs),
            "fired": len(fired),
            "recovered": float(np.mean([r["success"] for r in fired])) if fired else None,
            "recoverable": len(recoverable),
            "recovered_when_recoverable": float(np.mean([r["success"] for r in recoverable])) if recoverable else None,
            "replans_mean": float(np.mean([r["replans"] for r in fired])) if fired else None,
            "episode_wall_s_mean": float(np.mean([r["wall_s"] for r in rs])) if rs else None,
            "failures": sorted({r["status"] for r in fired if not r["success"]}),
        }
    summary = {
        "benchmark": "faults",
        "N_episodes": len(records),
        "faults": FAULTS,
        "results": results,
        "goal": ">= 95 % recovered where physically recoverable",
        "config": {
            "task": "insert_one (bench/solve.py), scene seeds 500..",
            "perception": "oracle, no noise",
            "max_replans": 3,
            "guard_force_N": 45.0,
            "grasp_force_limit_N": 60.0,
            "workers": args.workers,
        },
        "machine": machine(),
    }
    write_json(args.out / "faults.json", summary)
    for kind, row in results.items():
        print(
            f"{kind:6s} N={row['N']:3d} fired {row['fired']:3d} recovered {row['recovered']} "
            f"(recoverable {row['recoverable']}: {row['recovered_when_recoverable']}) replans {row['replans_mean']}"
        )


if __name__ == "__main__":
    main()
