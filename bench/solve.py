"""Solve benchmark: the taught skills planned and executed over seeded scenes, per goal family and
oracle pose noise, judged from simulator truth.

Usage: python bench/solve.py [--scenes 100] [--noise 0 1 2 3] [--noise-scenes 25] [--workers 1] [--resume]
       python bench/solve.py --perception posenet [--checkpoint PATH] [--clutter lookalikes|NAMES] [--sensor]
       [--calibration-error MM DEG] [--scenes 100] [--workers 1] [--resume]
Families: `insert_one` (one button on the table into a free slot), `three` (all three buttons into
three slots), `slot_to_slot` (a small button moved from its slot to another). About 9 s an episode on
one core here: the defaults (100 scenes at noise 0, 25 at each other level, 3 families) take about 80
minutes on one worker; `--scenes 10 --noise-scenes 5` takes about 10. With `--perception posenet` (no noise levels:
the network is the noise) the results go to `solve_posenet.json`, every failed episode is classified
(missed detection, wrong class, pose error -> grasp miss, jam at insertion, effects perceived but not
true, insertion failed and seen, perceived state has no plan, planning, pose error, other) from the first
perception checked against simulator truth and the executor's events; `believed_not_true` counts the
episodes whose tree ended believing its goals while the truth judge failed them. `--clutter lookalikes` puts
bench/decoys.py's untrained look-alike parts (a blue cap, a yellow puck, a grey plate; or `--clutter`
user objects by name) on the table of every scene, among the parts and a little around them, untold to the task:
the results go to `solve_<perception>_clutter.json`, with a failure cause for a look-alike taken for a
goal part and the share of episodes in which a look-alike ended more than 1 cm from where it lay (touched
by the arm or a part; the cap, lying on its side, then rolls). Every motion is checked against the robot's world
model (skills/world_model.py: the fixed cell and what was perceived), so a look-alike taken for the part
is what the fingers meet, and an object nobody perceived is not avoided, as on a real cell. An insertion
counts towards `insertion_after_pick` only when the pick before it held that part in truth; one made
with something else in the hand (a look-alike picked as the part) is counted apart, in
`insertions_after_a_false_pick`. `--sensor` shows every scene through `app.scene.with_sensor`'s camera
(grey-level noise, defocus and a distorting lens the calibration carries, as the held-out perception
scenes of bench/posenet.py are seen) rather than the ideal pinhole; the results go to `..._sensor.json`.
`--calibration-error MM DEG` tells the robot its table marker's pose that far off the truth in the table's
plane (shifted MM and turned DEG about its normal; one error an episode, drawn from its seed), as a real
cell's measured marker is: posenet places everything it sees through the marker, so every reading moves
with the error while the judge keeps the truth; the results go to `..._calibration.json`.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import machine, parser, run_scenes, write_json  # noqa: E402

FAMILIES = ("insert_one", "three", "slot_to_slot")


def make_task(family: str, seed: int, clutter: tuple[str, ...] = ()):
    """(scene, goals) for a family and seed; deterministic. The parts and goals do not depend on
    `clutter`, which is drawn after them."""
    from app.scene import Placement, random_scene
    from domains.buttons.catalogue import BOARDS, BUTTONS

    rng = np.random.default_rng(10_000 + seed)
    slots = [s for b in BOARDS.values() for s in b.slot_names]
    if family == "insert_one":
        scene = random_scene(seed, allow_side=False, slot_probability=0.3, clutter=clutter)
        on_table = [p.name for p in scene.placements if p.name in BUTTONS and p.slot is None]
        if not on_table:
            scene = random_scene(seed, allow_side=False, slot_probability=0.0, clutter=clutter)
            on_table = list(BUTTONS)
        taken = {p.slot for p in scene.placements if p.slot}
        free = [s for s in slots if s not in taken]
        button = on_table[int(rng.integers(len(on_table)))]
        return scene, [f"is_button_in_slot({button}, {free[int(rng.integers(len(free)))]})"]
    if family == "three":
        scene = random_scene(seed, allow_side=False, slot_probability=0.0, clutter=clutter)
        chosen = rng.choice(slots, size=3, replace=False)
        return scene, [f"is_button_in_slot({b}, {s})" for b, s in zip(BUTTONS, chosen, strict=True)]
    if family == "slot_to_slot":
        scene = random_scene(seed, allow_side=False, slot_probability=0.0, clutter=clutter)
        button = ["red_button", "arrow_button"][int(rng.integers(2))]
        start, goal = rng.choice(slots, size=2, replace=False)
        placements = tuple(Placement(p.name, slot=str(start)) if p.name == button else p for p in scene.placements)
        from dataclasses import replace

        return replace(scene, placements=placements), [f"is_button_in_slot({button}, {goal})"]
    raise ValueError(f"unknown family {family!r}; valid: {', '.join(FAMILIES)}")


_PLUGINS: dict = {}
POSE_ERROR_MM = 3.0  # a goal object perceived farther off than this is a pose error (the hole clearance is 0.5)
CLUTTER_MOVED_MM = 10.0  # a look-alike displaced farther than this by the end was disturbed


def _posenet(checkpoint: str | None):
    if checkpoint not in _PLUGINS:
        from perception.posenet.plugin import PosenetPerception

        _PLUGINS[checkpoint] = PosenetPerception(checkpoint)
    return _PLUGINS[checkpoint]


def first_look(cell, plugin, goal_objects: set[str]) -> dict:
    """What the plugin makes of the start scene, checked against truth: per inventory object found,
    named right (a reading nearest a clutter object is that object taken for the part), position error
    (mm)."""
    from app.executor import observe

    obs = observe(cell)
    dets = plugin.perceive(obs)
    clutter = [c.name for c in cell.scene.clutter]
    truth = {n: cell.pose(n)[:3, 3] for n in [*cell.scene.object_names, *clutter]}
    out = {}
    for name in cell.scene.object_names:
        mine = [d for d in dets if d.name == name]
        err = float(np.linalg.norm(mine[0].pose[:3, 3] - truth[name]) * 1000) if mine else None
        nearest = None
        if mine:
            nearest = min(truth, key=lambda n: np.linalg.norm(truth[n] - mine[0].pose[:3, 3]))
        out[name] = {
            "found": bool(mine),
            "error_mm": err,
            "wrong_class": bool(mine) and nearest != name and err > 20,
            "taken_for": nearest if bool(mine) and nearest in clutter and err > 20 else None,
            "goal": name in goal_objects,
        }
    out["_ambiguous"] = sum(1 for d in dets if d.name is None)
    return out


def classify(record: dict) -> str | None:
    """The first thing that went wrong in a failed episode."""
    if record["success"]:
        return None
    look = record.get("first_look") or {}
    goal = [v for k, v in look.items() if not k.startswith("_") and v["goal"]]
    if any(v.get("taken_for") for v in goal):
        return "look-alike taken for a part"
    if any(not v["found"] for v in goal):
        return "missed detection"
    if any(v["wrong_class"] for v in goal):
        return "wrong class"
    if record.get("goals_in_truth") and all(record["goals_in_truth"].values()):
        # every goal holds in the simulator, but the robot stopped without seeing it: a jam or a miss on
        # the way was recovered, and what failed is the last look (the oracle's noise reads a truly seated
        # button unseated in 48 % of looks at 2 mm: bench/seated_noise.py). Records before session 37
        # lack the truth and were counted under the first event instead.
        return "goals true, not perceived"
    events = [e["event"] for e in record.get("events", [])]
    if "grasp miss" in events or "lost grasp" in events:
        return "pose error -> grasp miss"
    if any(not pick["ok"] for pick in record["picks"]):
        # the fingers' width read a part held that the simulator's judge does not (one pad on it): the
        # part stayed where it was, the next look saw the take-out's effects missing, and it was retried
        return "pose error -> grasp miss"
    if "jammed" in events:
        return "jam at insertion"
    if "fingers stuck" in events:
        return "fingers stuck at release"
    if record.get("believed"):  # the tree saw every effect; the truth judge did not (records since session 28)
        return "effects perceived, not true"
    if any(not i["ok"] for i in record["inserts"]):
        return "insertion failed, seen"
    if record["status"] == "unsolvable" and record.get("first_look"):
        # the same seeded tasks all plan from simulator truth (the oracle run), so here the perceived
        # start state is what has no plan: a button seen lying down or in the wrong place
        return "perceived state has no plan"
    if record["status"] in ("unsolvable", "invalid-plan"):
        return "planning"
    if any(v["error_mm"] is not None and v["error_mm"] > POSE_ERROR_MM for v in goal):
        return "pose error"
    return "other"


def episode(
    job: tuple[int, str, float],
    perception: str = "oracle",
    checkpoint: str | None = None,
    clutter: tuple = (),
    sensor: bool = False,
    calibration: tuple[float, float] = (0.0, 0.0),
) -> dict:
    seed, family, noise = job
    from app.cell import Cell
    from app.scene import with_sensor
    from app.solve import parse_goals, solve
    from domains import library
    from perception.oracle import OraclePerception

    scene, goal_texts = make_task(family, seed, clutter)
    if sensor:  # the camera a real cell has: grey-level noise, defocus, a distorting lens (calibrated)
        scene = with_sensor(scene)
    actions = library.load()
    look = None
    with Cell(scene) as cell:
        cell.calibration_error = calibration_error(seed, *calibration)
        clutter_start = {c.name: cell.pose(c.name)[:3, 3].copy() for c in scene.clutter}
        goals = parse_goals(goal_texts, scene.object_names)
        if perception == "posenet":
            plugin = _posenet(checkpoint)
            from domains.buttons.catalogue import BUTTONS, slot_board

            look = first_look(
                cell,
                plugin,
                {a if a in BUTTONS else slot_board(a).name for g in goals for a in g.args if a != "gripper"},
            )
        else:
            plugin = OraclePerception(noise, noise, seed=seed)
        report = solve(cell, actions, goals, plugin)
        clutter_moved = {n: float(np.linalg.norm(cell.pose(n)[:3, 3] - xyz) * 1000) for n, xyz in clutter_start.items()}
    picks, inserts = [], []
    truly_held: dict[str, bool] = {}  # button -> whether its last pick held it in truth
    for entry in report.log:
        if "truth" not in entry:
            continue
        action = entry["node"].split("effects: ", 1)[1]
        kind = action.split("(")[0]
        button = action.split("(")[1].split(",")[0]
        if kind.startswith(("pick_", "take_out_")):
            picks.append({"button": button, "ok": bool(entry["truth"])})
            truly_held[button] = bool(entry["truth"])
        elif kind.startswith("insert_"):
            inserts.append(
                {"button": button, "ok": bool(entry["truth"]), "after_true_pick": truly_held.get(button, True)}
            )
    return {
        "seed": seed,
        "family": family,
        "noise": noise,
        "goals": goal_texts,
        "success": report.success,
        "status": report.status,
        "believed": report.believed,
        "replans": report.replans,
        "plan_s": float(sum(report.plan_seconds)),
        "wall_s": report.wall_seconds,
        "sim_s": report.sim_seconds,
        "picks": picks,
        "inserts": inserts,
        "events": [
            e
            for e in report.events
            if e["event"]
            in ("grasp miss", "lost grasp", "jammed", "found the hole", "fingers stuck", "refused", "looked again")
        ],
        "first_look": look,
        "clutter_moved_mm": clutter_moved,
        "goals_in_truth": report.goals_in_truth,
    }


def calibration_error(seed: int, mm: float, deg: float) -> np.ndarray:
    """The marker's calibration error for scene `seed`: one error for the whole episode, as a real
    cell's measurement of its marker against the robot's base is one error for every look."""
    from app.cell import marker_calibration_error

    return marker_calibration_error(mm, deg, seed=20_000 + seed)


def _rate(xs: list[bool]) -> float | None:
    return float(np.mean(xs)) if xs else None


def _causes(rs: list[dict]) -> dict[str, int]:
    causes: dict[str, int] = {}
    for r in rs:
        c = classify(r)
        if c:
            causes[c] = causes.get(c, 0) + 1
    return causes


def summarise(records: list[dict]) -> dict:
    out = {}
    for noise in sorted({r["noise"] for r in records}):
        for family in FAMILIES:
            rs = [r for r in records if r["noise"] == noise and r["family"] == family]
            if not rs:
                continue
            picks = [p for r in rs for p in r["picks"]]
            per_type = {}
            for b in sorted({p["button"] for p in picks}):
                per_type[b] = _rate([p["ok"] for p in picks if p["button"] == b])
            out[f"noise_{noise:g}/{family}"] = {
                "N": len(rs),
                "task_success": _rate([r["success"] for r in rs]),
                "pick_success": _rate([p["ok"] for p in picks]),
                "pick_success_by_button": per_type,
                # records before session 27 carry no `after_true_pick`: every insertion counted then
                "insertion_after_pick": _rate(
                    [i["ok"] for r in rs for i in r["inserts"] if i.get("after_true_pick", True)]
                ),
                "insertions_after_a_false_pick": sum(
                    not i.get("after_true_pick", True) for r in rs for i in r["inserts"]
                ),
                # episodes whose tree ended believing its goals while the truth judge failed them
                "believed_not_true": sum(bool(r.get("believed")) and not r["success"] for r in rs),
                "replans_mean": float(np.mean([r["replans"] for r in rs])),
                "plan_s_mean": float(np.mean([r["plan_s"] for r in rs])),
                "episode_wall_s_mean": float(np.mean([r["wall_s"] for r in rs])),
                # perceptions where one look left a button standing nowhere, and more were fused
                "looked_again_episodes": _rate(
                    [any(e["event"] == "looked again" for e in r.get("events", [])) for r in rs]
                ),
                "failures": sorted({r["status"] for r in rs if not r["success"]}),
                "failure_causes": _causes(rs),
            }
            if any(r.get("clutter_moved_mm") for r in rs):
                row = out[f"noise_{noise:g}/{family}"]
                row["clutter_moved_episodes"] = _rate(
                    [max(r["clutter_moved_mm"].values()) > CLUTTER_MOVED_MM for r in rs]
                )
                # any part, goal or not, read at a look-alike's place in the first look
                row["first_look_on_clutter_episodes"] = _rate(
                    [any(v.get("taken_for") for k, v in (r["first_look"] or {}).items() if k[0] != "_") for r in rs]
                )
    return out


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=100)
    p.add_argument(
        "--noise",
        type=float,
        nargs="+",
        default=[0.0, 1.0, 2.0, 3.0],
        help="oracle pose noise levels, mm and degrees alike (default 0 1 2 3)",
    )
    p.add_argument("--noise-scenes", type=int, default=25, help="scenes per family at each noise > 0 (default 25)")
    p.add_argument(
        "--families", nargs="+", default=list(FAMILIES), help=f"goal families (default {' '.join(FAMILIES)})"
    )
    p.add_argument(
        "--summarise-only",
        action="store_true",
        help="write solve.json from the finished episodes on disk without running more (an early stop)",
    )
    p.add_argument("--perception", default="oracle", choices=["oracle", "posenet"])
    p.add_argument("--checkpoint", help="posenet checkpoint (default: the shipped one)")
    p.add_argument(
        "--clutter",
        help="untold objects on every table: 'lookalikes' (bench/decoys.py's, made as user objects under "
        "--objects-dir) or user object names, comma-separated",
    )
    p.add_argument(
        "--objects-dir", type=Path, default=Path("runs/clutter/objects"), help="user catalogue for lookalikes"
    )
    p.add_argument(
        "--sensor",
        action="store_true",
        help="every scene seen through app.scene.with_sensor's camera (grey-level noise 2, blur 0.6 px, a "
        "distorting lens in the calibration) instead of the ideal one",
    )
    p.add_argument(
        "--calibration-error",
        type=float,
        nargs=2,
        default=[0.0, 0.0],
        metavar=("MM", "DEG"),
        help="the table marker's calibrated pose this far off its truth in the table's plane (a direction and a "
        "sense of turn drawn per scene), as the robot is told it; posenet places what it sees through it (the "
        "oracle reads the simulator)",
    )
    args = p.parse_args()
    if any(args.calibration_error) and args.perception == "oracle":
        p.error(
            "--calibration-error: the oracle reads poses from the simulator, not through the marker; "
            "use --perception posenet"
        )
    name = "solve" if args.perception == "oracle" else "solve_posenet"
    clutter: tuple[str, ...] = ()
    if args.clutter:
        clutter = tuple(_clutter_objects(args.clutter, args.objects_dir).split(","))
        name += "_clutter"
    if args.sensor:
        name += "_sensor"
    if any(args.calibration_error):
        name += "_calibration"
    if args.perception == "posenet":
        args.noise = [0.0]
    index = {}
    for noise in args.noise:
        n = args.scenes if noise == 0 else min(args.scenes, args.noise_scenes)
        index |= {job_key(seed, fam, noise): (seed, fam, noise) for fam in args.families for seed in range(n)}
    # round-robin over (noise, family) cells, so a run stopped early has every cell at a similar N
    order = sorted(index, key=lambda i: (index[i][0], index[i][2], index[i][1]))
    if args.summarise_only:
        import json

        lines = (args.out / f"{name}.partial.jsonl").read_text().splitlines()
        records = [r for r in map(json.loads, filter(None, lines)) if r["seed"] in index]
    else:
        records = run_scenes(
            name,
            _Job(index, args.perception, args.checkpoint, clutter, args.sensor, tuple(args.calibration_error)),
            order,
            args.workers,
            args.resume,
            args.out,
        )
    summary = {
        "benchmark": name,
        "N_episodes": len(records),
        "complete": len(records) == len(index),
        "results": summarise(records),
        "goal": "100 % pick and >= 99 % insertion at noise 0"
        if args.perception == "oracle"
        else "pick >= 98 %, insertion after pick >= 95 % (thesis real robot: 17/20, 71 %)",
        "config": {
            "perception": args.perception,
            "checkpoint": args.checkpoint if args.perception == "posenet" else None,
            "noise_levels_mm_deg": args.noise,
            "scenes_noise0": args.scenes,
            "scenes_per_noise": args.noise_scenes,
            "families": args.families,
            "clutter": list(clutter),
            "camera": "sensor: noise 2, blur 0.6 px, lens AZURE_LIKE_DISTORTION" if args.sensor else "ideal",
            "marker_calibration_error_mm_deg": args.calibration_error,
            "planner": "pyperplan",
            "max_replans": 3,
            "grasp_force_limit_N": 60.0,
            "hole_radial_clearance_mm": 0.5,
            "hole_chamfer_mm": 1.5,
            "judge": "simulator truth: seated within 1.5 mm and 3 deg; held = grasp constraint (made on a pinch: "
            "both pads pressing within 45 deg of the closing axis) and the part within 30 mm of the tcp",
            "workers": args.workers,
        },
        "machine": machine(),
    }
    write_json(args.out / f"{name}.json", summary)
    for key, row in summary["results"].items():
        print(
            f"{key:26s} N={row['N']:3d} task {row['task_success']:.3f} pick {row['pick_success']} "
            f"insert {row['insertion_after_pick']} replans {row['replans_mean']:.2f} "
            f"wall {row['episode_wall_s_mean']:.1f}s"
            + (f" causes {row['failure_causes']}" if row["failure_causes"] else "")
        )


def _clutter_objects(text: str, folder: Path) -> str:
    """`--clutter` as user object names; 'lookalikes' makes bench/decoys.py's look-alikes in `folder` and
    points the user catalogue there (worker processes inherit it). An unknown name stops the run here,
    in one line, before any scene is built."""
    import os

    from domains import user_objects

    if text == "lookalikes":
        from bench.decoys import lookalike_objects

        return lookalike_objects(folder)
    os.environ.setdefault("TEACHCELL_OBJECTS", str(folder.resolve()))
    missing = [n for n in text.split(",") if user_objects.load(n) is None]
    if missing:
        known = ", ".join(user_objects.all_objects()) or "none"
        where = user_objects.catalogue_dir()
        raise SystemExit(
            f"--clutter: {', '.join(missing)} not in the user catalogue {where} (it has: {known}); or lookalikes"
        )
    return text


def job_key(seed: int, family: str, noise: float) -> str:
    """An episode's key in the partial records: the same for any --scenes, so a run resumed with more
    scenes keeps what it has."""
    return f"{family}/{seed}/{noise:g}"


class _Job:
    """Picklable job: key -> (seed, family, noise); the record keeps the key as its `seed` field."""

    def __init__(
        self,
        index: dict,
        perception: str = "oracle",
        checkpoint: str | None = None,
        clutter: tuple = (),
        sensor: bool = False,
        calibration: tuple[float, float] = (0.0, 0.0),
    ):
        self.index, self.perception, self.checkpoint, self.clutter = index, perception, checkpoint, clutter
        self.sensor, self.calibration = sensor, calibration

    def __call__(self, i: str) -> dict:
        rec = episode(self.index[i], self.perception, self.checkpoint, self.clutter, self.sensor, self.calibration)
        rec["scene_seed"] = rec["seed"]
        rec["seed"] = i
        return rec


if __name__ == "__main__":
    main()
