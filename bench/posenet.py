"""posenet benchmark: image -> predicates frames per second per preset, and accuracy on full cell renders
and on an AR test split, raw network poses beside support-prior poses.

Usage: python bench/posenet.py [--scenes 40] [--workers 1] [--resume] [--checkpoint PATH] [--data DIR]
       [--ar-images 400] [--fps-frames 30] [--ideal-camera] [--tag NAME] [--only-fps] [--loaded 20]
`--scenes` full cell renders (physics-settled random scenes with seeds 5000 + i, never used for training, seen
through `app.scene.with_sensor`'s camera: sensor noise, blur and a distorting lens, which the plugin
undistorts from the calibration; `--ideal-camera` for none of it), scored against simulator truth; each also
gives the scene manager's predicates against the truth state. Those are first looks, where a third of the
buttons sit in slots. `--loaded` more scenes (seeds 6000 + i) have every button seated, so at least two sit
side by side on one board: the state the loop perceives after its second insertion, where a net that reads a
seated button beside another as an empty slot stops a task (session 18's net, scene 12). `--data` adds the
test split of an AR dataset. FPS is the plugin end to end (undistortion, marker, crop, network, decode, prior, edge
alignment, scene manager) on this CPU, one frame at a time and as a camera stream (the next frame's network beside
this frame's table rules: more frames a second, each a little later); `phi0` is timed with untrained weights (speed
only: no phi0 checkpoint is trained on two cores). Speed wants the CPU to itself: `--fps-frames 0` skips it while
other jobs run, `--only-fps` measures it later into the same results file. About 8 min for `--scenes 30 --ar-images
400` beside nothing else; the 20 loaded scenes add half a minute.
"""

from __future__ import annotations

import itertools
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench.common import machine, parser, run_scenes, worker_threads, write_json  # noqa: E402

SEED_BASE = 5000
LOADED_SEED_BASE = 6000  # loaded scenes: every button seated
_PLUGIN = {}


def _plugin(checkpoint: str, engine: str = "auto"):
    if (checkpoint, engine) not in _PLUGIN:
        from perception.posenet.plugin import PosenetPerception

        _PLUGIN[checkpoint, engine] = PosenetPerception(checkpoint, engine=engine)
    return _PLUGIN[checkpoint, engine]


def truth_instances(cell, classes, T_cam_world):
    from domains.buttons.catalogue import BUTTONS
    from perception.posenet.data import Instance
    from perception.visibility import face_visible

    out = []
    for name in cell.scene.object_names:
        T = T_cam_world @ cell.pose(name)
        label = name
        if name in ("red_button", "arrow_button") and not face_visible(T, BUTTONS[name].face_centre):
            label = "unknown_button"
        out.append(Instance(classes.names.index(label), T[:3, :3], T[:3, 3], 1.0))
    return out


def held_out_scene(seed: int, sensor: bool = True, loaded: bool = False):
    """Held-out scene `seed` (SEED_BASE + seed, never trained on), through the sensor unless `sensor`
    is off; `loaded`: LOADED_SEED_BASE + seed with every button in a slot."""
    from app.scene import random_scene, with_sensor

    spec = random_scene(LOADED_SEED_BASE + seed, slot_probability=1.0) if loaded else random_scene(SEED_BASE + seed)
    return with_sensor(spec) if sensor else spec


def cell_scene(seed: int, checkpoint: str, sensor: bool = True, loaded: bool = False) -> dict:
    from app.cell import Cell
    from app.executor import observe
    from app.judge import truth_state
    from perception.posenet.data import region_box
    from perception.posenet.evaluate import POINTS, Scored, class_symmetries, score_image
    from perception.scene import SceneManager

    plugin = _plugin(checkpoint)
    classes = plugin.predictor.classes
    with Cell(held_out_scene(seed, sensor, loaded)) as cell:
        obs = observe(cell)
        t0 = time.perf_counter()
        dets = plugin.perceive(obs)
        state = SceneManager(obs.inventory).state(dets, None, obs.finger_width)
        seconds = time.perf_counter() - t0
        truth = truth_state(cell)
        T_cam_world = np.linalg.inv(cell.camera_pose)
        f = Scored(
            plugin.last["image"],  # the undistorted frame, with the pinhole intrinsics it has
            plugin.last["intrinsics"].K,
            plugin.last["marker_camera"],
            truth_instances(cell, classes, T_cam_world),
            seed,
            0,
            region_box(*obs.workspace),  # the cell's workspace, whatever region the network learned
        )
        scored = score_image(
            plugin.predictor, f, classes.points(POINTS, seed=1).astype(float), class_symmetries(classes)
        )
        marker_truth = T_cam_world @ cell.marker_pose()
        marker_err_mm = float(np.linalg.norm(marker_truth[:3, 3] - plugin.last["marker_camera"][:3, 3]) * 1000)
    slot_atoms = lambda s: {str(a) for a in s if a.predicate in ("is_button_in_slot", "is_slot_empty")}  # noqa: E731
    p, t = slot_atoms(state), slot_atoms(truth)
    return {
        "seed": seed,
        "missed_atoms": sorted(t - p),
        "extra_atoms": sorted(p - t),
        "rows": scored["rows"],
        "rows_edges": scored["rows_edges"],
        "state_exact": p == t,
        "slot_atoms": {"tp": len(p & t), "fp": len(p - t), "fn": len(t - p)},
        "perceive_s": seconds,
        "marker_error_mm": marker_err_mm,
        "ambiguous": sum(1 for d in dets if d.name is None),
    }


def fps(checkpoint: str, frames: int, sensor: bool = True, engine: str = "auto") -> dict:
    """End-to-end plugin rate on one cell scene (image in memory -> undistortion -> predicates): one
    frame at a time (`fps`, its median), and as a stream with the next frame looked at meanwhile
    (`streamed_fps` over all frames, each frame's median latency from its look's start)."""
    from app.cell import Cell
    from app.executor import observe
    from perception.scene import SceneManager

    plugin = _plugin(checkpoint, engine)
    with Cell(held_out_scene(0, sensor)) as cell:
        obs = observe(cell)
    manager = SceneManager(obs.inventory)
    for _ in range(3):
        manager.state(plugin.perceive(obs))
    times, network = [], []
    for _ in range(frames):
        t0 = time.perf_counter()
        manager.state(plugin.perceive(obs))
        times.append(time.perf_counter() - t0)
        network.append(plugin.last["timing"]["network_s"])
    # the same frames as a camera stream (`PosenetPerception.stream`): the next frame's network runs
    # while this one's detections are put on the table and turned into predicates
    latency = []
    t0 = time.perf_counter()
    for dets in plugin.stream(itertools.repeat(obs, frames)):
        manager.state(dets)
        latency.append(plugin.last["latency_s"])
    streamed = frames / (time.perf_counter() - t0)
    return {
        "fps": 1.0 / float(np.median(times)),
        "median_ms": float(np.median(times) * 1000),
        "network_ms": float(np.median(network) * 1000),
        "streamed_fps": streamed,
        "streamed_latency_ms": float(np.median(latency) * 1000),
        "engine": plugin.last["timing"]["engine"],
        "frames": frames,
    }


def keep_earlier(result: dict, path: Path) -> None:
    """A resumed run keeps what the results file at `path` already held and this run did not measure
    again (the speed, under `--fps-frames 0`; the AR split, without `--data`), instead of writing over
    it: session 41 lost a speed measurement so, and measured it again."""
    if not path.exists():
        return
    earlier = json.loads(path.read_text())
    for key, frames in (("fps", "fps_frames"), ("ar_test", "ar_images")):
        if key not in result and key in earlier:
            result[key] = earlier[key]
            result["config"][frames] = earlier.get("config", {}).get(frames, result["config"][frames])


def untrained_checkpoint(preset_name: str, like: str, folder: Path) -> str:
    import torch

    from perception.posenet.checkpoint import save_shipped
    from perception.posenet.model import PoseNet
    from perception.posenet.presets import preset

    cfg = torch.load(like, map_location="cpu", weights_only=True)["config"]
    p = preset(preset_name)
    model = PoseNet(p, len(cfg["classes"]["names"]), load_pretrained=False)
    path = folder / f"untrained_{preset_name}.pt"
    roi = cfg["roi_box"] if p.roi else None
    save_shipped(model.state_dict(), {**cfg, "preset": p.to_dict(), "roi_box": roi, "untrained": True}, path)
    return str(path)


def cell_summary(recs: list[dict], checkpoint: str, scenes: int, sensor: bool, base: int = SEED_BASE) -> dict:
    """Per-class and average AP / AD-S / ADD-S (raw, prior, edges) and slot-atom F1 over scored scenes."""
    from perception.posenet.evaluate import variant_summaries

    classes = _plugin(checkpoint).predictor.classes
    rows = [r for rec in recs for r in rec["rows"]]
    rows_edges = [r for rec in recs for r in rec["rows_edges"]]
    atoms = {k: sum(r["slot_atoms"][k] for r in recs) for k in ("tp", "fp", "fn")}
    prec = atoms["tp"] / max(1, atoms["tp"] + atoms["fp"])
    rec_ = atoms["tp"] / max(1, atoms["tp"] + atoms["fn"])
    return {
        "N": len(recs),
        "seeds": f"{base}..{base + scenes - 1}",
        "camera": "sensor: noise 2, blur 0.6 px, lens AZURE_LIKE_DISTORTION" if sensor else "ideal",
        **variant_summaries(rows, rows_edges, classes),
        "slot_state_exact": sum(r["state_exact"] for r in recs) / max(1, len(recs)),
        "slot_atoms": atoms | {"precision": prec, "recall": rec_, "f1": 2 * prec * rec_ / max(1e-9, prec + rec_)},
        "marker_error_mm_mean": float(np.mean([r["marker_error_mm"] for r in recs])) if recs else None,
        "ambiguous_detections": sum(r["ambiguous"] for r in recs),
        "wrong_atoms": {  # per scene: true atoms not perceived (-) and perceived atoms not true (+)
            str(r["seed"]): [f"-{a}" for a in r["missed_atoms"]] + [f"+{a}" for a in r["extra_atoms"]]
            for r in recs
            if r.get("missed_atoms") or r.get("extra_atoms")
        },
    }


class Work:
    def __init__(self, checkpoint: str, sensor: bool, workers: int, loaded: bool = False):
        self.checkpoint, self.sensor, self.workers, self.loaded = checkpoint, sensor, workers, loaded

    def __call__(self, seed: int) -> dict:
        worker_threads(self.workers)
        return cell_scene(seed, self.checkpoint, self.sensor, self.loaded)


def main() -> None:
    p = parser(__doc__.splitlines()[0], scenes=40)
    p.add_argument("--checkpoint", help="posenet checkpoint (default: the shipped one)")
    p.add_argument("--data", type=Path, help="AR dataset whose test split is scored too")
    p.add_argument("--ar-images", type=int, default=400)
    p.add_argument("--fps-frames", type=int, default=30, help="0: no speed measurement")
    p.add_argument("--ideal-camera", action="store_true", help="cell scenes without noise, blur and lens")
    p.add_argument("--tag", default="", help="results as posenet_TAG.json (to compare checkpoints)")
    p.add_argument("--only-fps", action="store_true", help="speed only, into the results file (made if missing)")
    p.add_argument("--loaded", type=int, default=20, help="cell scenes with every button seated (default 20)")
    args = p.parse_args()
    name = f"posenet_{args.tag}" if args.tag else "posenet"
    from perception.posenet.evaluate import VARIANTS, _clean, evaluate
    from perception.posenet.plugin import default_checkpoint

    checkpoint = str(args.checkpoint or default_checkpoint() or "")
    if not checkpoint:
        raise SystemExit("bench/posenet.py: no checkpoint shipped; pass --checkpoint PATH")
    result: dict = {"benchmark": "posenet", "checkpoint": checkpoint, "machine": machine()}
    report = Path(checkpoint).with_suffix(".report.json")
    if report.exists():
        result["training"] = json.loads(report.read_text()).get("training")
    with tempfile.TemporaryDirectory() as tmp:
        if args.fps_frames:
            sensor = not args.ideal_camera
            phi0 = untrained_checkpoint("phi0", checkpoint, Path(tmp))
            result["fps"] = {
                "lite": fps(checkpoint, args.fps_frames, sensor),
                "lite, torch eager": fps(checkpoint, args.fps_frames, sensor, engine="torch"),
                "phi0 (untrained, speed only)": fps(phi0, args.fps_frames, sensor),
                "phi0, torch eager": fps(phi0, args.fps_frames, sensor, engine="torch"),
            }
            print("fps:", {k: round(v["fps"], 1) for k, v in result["fps"].items()})
            print("streamed fps:", {k: round(v["streamed_fps"], 1) for k, v in result["fps"].items()})
        if args.only_fps:  # speed alone on the CPU, into the results of an earlier accuracy run
            # or, where there is none yet, a record of its own: the minutes measured are not lost
            path = args.out / f"{name}.json"
            earlier = json.loads(path.read_text()) if path.exists() else {**result, "config": {}}
            here = result["machine"]  # the speed's own machine: the accuracy run's may have been another
            earlier["fps"] = result["fps"] | {"measured": here["date"] + ", alone, --only-fps", "machine": here}
            earlier["config"]["fps_frames"] = args.fps_frames
            write_json(path, _clean(earlier))
            return
        work = Work(checkpoint, not args.ideal_camera, args.workers)
        recs = run_scenes(name, work, range(args.scenes), args.workers, args.resume, args.out)
        result["cell_scenes"] = cell_summary(recs, checkpoint, args.scenes, not args.ideal_camera)
        if args.loaded:
            work = Work(checkpoint, not args.ideal_camera, args.workers, loaded=True)
            recs = run_scenes(f"{name}_loaded", work, range(args.loaded), args.workers, args.resume, args.out)
            summary = cell_summary(recs, checkpoint, args.loaded, not args.ideal_camera, LOADED_SEED_BASE)
            result["cell_scenes_loaded"] = summary
        if args.data:
            m = evaluate(args.data, Path(checkpoint), Path(tmp) / "ar", limit=args.ar_images, overlays=0)
            result["ar_test"] = {
                "data": str(args.data),
                "images": m["images"],
                **{k: m[k] for k in VARIANTS},
                "acting_misses": m["acting_misses"],
            }
    result["config"] = {
        "scenes": args.scenes,
        "workers": args.workers,
        "fps_frames": args.fps_frames,
        "ar_images": args.ar_images if args.data else 0,
        "ideal_camera": args.ideal_camera,
        "loaded": args.loaded,
    }
    if args.resume:
        keep_earlier(result, args.out / f"{name}.json")
    write_json(args.out / f"{name}.json", _clean(result))
    for where in ("cell_scenes", "cell_scenes_loaded", "ar_test"):
        if where in result:
            for key in VARIANTS:
                a = result[where][key]["average"]
                print(
                    f"{where} {key}: AP {a['ap']:.3f}  AD-S {a['ads_mm']:.2f} mm  ADD-S {100 * a['adds_correct']:.1f} %"
                )
    for where in ("cell_scenes", "cell_scenes_loaded"):
        if where in result:
            r = result[where]
            f1, exact = r["slot_atoms"]["f1"], 100 * r["slot_state_exact"]
            print(f"{where}: slot atoms F1 {f1:.3f}, state exact {exact:.0f} %")
    print(f"wrote {args.out / (name + '.json')}")


if __name__ == "__main__":
    main()
