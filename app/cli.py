"""The `teachcell` command line; each subcommand is a thin layer over the library."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from app.faults import FaultError, FaultInjector, parse_fault
from app.scene import SceneError, load_scene, random_scene
from app.teach import DemoError
from domains.atoms import VocabularyError
from domains.library import LibraryError
from domains.planner import PlannerError
from domains.user_objects import ObjectError
from perception.backgrounds import CalibrationError
from perception.plugin import PerceptionError


def _scene(args, **random_options):
    """The scene asked for, seen through a real sensor's camera with `--sensor`."""
    scene = load_scene(args.scene) if args.scene else random_scene(args.seed, **random_options)
    if getattr(args, "sensor", False):
        from app.scene import with_sensor

        scene = with_sensor(scene)
    return scene


def cmd_cell(args) -> int:
    import cv2

    from app.cell import Cell

    scene = _scene(args)
    with Cell(scene, gui=args.gui) as cell:
        print(f"cell: scene seed {scene.seed}, objects: {', '.join(cell.bodies)}")
        for name in cell.bodies:
            from domains import pose as P

            print(f"  {name:14s} {P.describe(cell.pose(name))}")
        if args.snapshot:
            out = Path(args.snapshot)
            out.parent.mkdir(parents=True, exist_ok=True)
            frame = cell.render()
            tmp = out.with_name(out.stem + ".tmp" + out.suffix)
            cv2.imwrite(str(tmp), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
            tmp.replace(out)
            print(f"snapshot: {out} ({frame.rgb.shape[1]}x{frame.rgb.shape[0]})")
        if args.save_scene:
            Path(args.save_scene).write_text(scene.to_yaml())
            print(f"scene: {args.save_scene}")
        if args.gui:
            input("GUI open; press Enter to close ")
    return 0


def _perception(args):
    """The plugin asked for; `auto` is posenet when its extra and checkpoint are installed, else oracle."""
    from perception.plugin import available, load

    name = args.perception
    options = {}
    if name == "auto":
        name, why = "oracle", "posenet is not installed"
        if "posenet" in available() and importlib.util.find_spec("torch") is None:
            why = "posenet's extra (torch, timm, effdet) is not installed"
        elif "posenet" in available():
            try:
                from perception.posenet.plugin import default_checkpoint

                if args.checkpoint or default_checkpoint() is not None:
                    name, why = "posenet", "posenet and its checkpoint are installed"
                else:
                    why = "posenet is installed but has no checkpoint"
            except ImportError as exc:
                why = f"posenet cannot be imported ({exc})"
        print(f"perception: {name} ({why})")
    if name == "oracle":
        options = {
            "noise_mm": args.noise_mm,
            "noise_deg": args.noise_deg,
            "dropout": args.dropout,
            "seed": args.seed,
            "hide_faces": getattr(args, "hide_faces", False),
        }
    elif name == "posenet":
        options = {"checkpoint": args.checkpoint, "prior": not args.no_prior, "refine": not args.no_refine}
    try:
        return load(name, **options)
    except FileNotFoundError as exc:
        raise PerceptionError(str(exc)) from exc


def cmd_teach(args) -> int:
    from app.teach import describe, learn, load_demo, perform, save_recording, update_library
    from domains.library import DOMAIN_DIR

    folder = Path(args.domain_dir) if args.domain_dir else DOMAIN_DIR
    perception = _perception(args)
    learned = []
    if args.gui:
        learned += _teach_kinesthetic(args, perception)
    elif not args.demo:
        raise DemoError("teach needs --demo FILE (repeatable) or --gui for kinesthetic teaching")
    for demo_path in args.demo or []:
        demo = load_demo(demo_path)
        print(f"teach: {demo_path}: {len(demo.actions)} action(s) in scene seed {demo.scene.seed}")
        recorded = perform(demo, perception)
        out = Path(args.record_dir) / (Path(demo_path).stem + ".recording.yaml")
        save_recording(out, demo, recorded)
        print(f"  recording: {out}")
        learned += learn(recorded)
    actions = update_library(learned, folder, fresh=args.fresh)
    print(f"domain: {folder / 'domain.pddl'} ({len(actions)} actions)")
    for a in actions:
        print(f"  {describe(a)}")
    return 0


def _teach_kinesthetic(args, perception):
    from app.cell import Cell
    from app.executor import CellExecutor
    from app.kinesthetic import KinestheticTeacher, run_gui
    from app.teach import Demo, learn, save_recording
    from perception.scene import SceneManager

    scene = _scene(args)
    with Cell(scene, gui=True) as cell:
        teacher = KinestheticTeacher(cell, CellExecutor(cell, perception, SceneManager(scene.object_names)))
        recorded = run_gui(teacher)
    out = Path(args.record_dir) / f"kinesthetic_seed{scene.seed}.recording.yaml"
    save_recording(out, Demo("kinesthetic", scene, ()), recorded)
    print(f"  recording: {out}")
    return learn(recorded)


def cmd_solve(args) -> int:
    from app.cell import Cell
    from app.solve import parse_goals, solve
    from domains import library
    from domains.library import DOMAIN_DIR

    scene = _scene(args, allow_side=False)
    goals = parse_goals(args.goal, scene.object_names)
    actions = library.load(Path(args.domain_dir) if args.domain_dir else DOMAIN_DIR)
    perception = _perception(args)
    if args.calibration_error and perception.name == "oracle":
        raise PerceptionError(
            "--calibration-error: the oracle reads poses from the simulator, not through the marker; "
            "use --perception posenet"
        )
    faults = FaultInjector([parse_fault(f) for f in args.inject], seed=args.seed) if args.inject else None
    with Cell(scene, gui=args.gui) as cell:
        if args.calibration_error:
            from app.cell import marker_calibration_error

            mm, deg = args.calibration_error
            cell.calibration_error = marker_calibration_error(mm, deg, seed=args.seed)
            print(f"marker calibration: told {mm:g} mm and {deg:g} deg off its truth in the table's plane")
        recorder = None
        if args.record:
            from app.episode import EpisodeRecorder

            recorder = EpisodeRecorder(args.record, cell)
        report = solve(
            cell,
            actions,
            goals,
            perception,
            planner=args.planner,
            max_replans=args.max_replans,
            tree_png=args.tree_png,
            faults=faults,
            recorder=recorder,
        )
    if report.planner_note:
        print(f"planner: {report.planner} ({report.planner_note})")
    print("initial state: " + ", ".join(report.initial_state))
    for i, p in enumerate(report.plans):
        print(f"plan {i + 1}: " + (" -> ".join(p) if p else "(empty: the goal already holds)"))
    print(report.tree)
    for entry in report.log:
        print(f"  [{entry['status']:7s}] {entry['node']}: {entry['detail']}")
    for f in report.faults:
        print(f"fault {f['kind']}@{f['step']}: " + (f["detail"] if f["fired"] else "did not fire"))
    print("final state (perceived): " + ", ".join(report.final_state))
    print(
        "goals in simulator truth: "
        + ", ".join(f"{g}={'yes' if ok else 'NO'}" for g, ok in report.goals_in_truth.items())
    )
    if report.table_error:
        e = report.table_error
        print(
            f"table frame from {e['markers_declared']} marker(s): {e['marker_mm']:.2f} mm / {e['marker_deg']:.2f} deg "
            f"off at the marker, {e['at_table_centre_mm']:.2f} mm at the table centre (against simulator truth)"
        )
    print(
        f"result: {report.status}, {report.replans} re-plan(s), {report.wall_seconds:.1f} s wall, "
        f"{report.sim_seconds:.1f} s simulated"
    )
    if report.believed and not report.success:
        missing = ", ".join(g for g, held in report.goals_in_truth.items() if not held)
        print(f"the tree perceived every goal, but the simulator does not show {missing}")
    if args.tree_png:
        print(
            f"tree: {args.tree_png}" if Path(args.tree_png).exists() else "tree: PNG skipped (graphviz `dot` missing)"
        )
    if args.report:
        from domains import atomic

        out = Path(args.report)
        atomic.write_json(out, report.to_dict())
        print(f"report: {out}")
    if args.record:
        print(f"episode: {args.record} (see it with: teachcell show {args.record})")
    return 0 if report.success else 1


def cmd_objects(args) -> int:
    from app.objects import describe, preview, write_model
    from domains import user_objects

    if args.action == "list":
        found = user_objects.all_objects()
        print(f"user catalogue: {user_objects.catalogue_dir()}")
        for spec in found.values():
            print("  " + describe(spec))
        if not found:
            print("  (empty: add one with `teachcell objects add NAME --mesh FILE --unit mm`)")
        return 0
    rgba = tuple(float(v) for v in args.rgba.split(","))
    if len(rgba) != 4 or not all(0 <= v <= 1 for v in rgba):
        raise user_objects.ObjectError(f"--rgba {args.rgba!r}: four numbers 0..1 separated by commas")
    spec = user_objects.add_object(
        args.name, args.mesh, args.unit, args.symmetry, args.texture, rgba, args.mass, force=args.force
    )
    info = write_model(spec)[str(spec.obj_id)]
    print(describe(spec))
    print(f"diameter {info['diameter']:.1f} mm; preview: {preview(spec)}")
    return 0


def cmd_show(args) -> int:
    from app.show import show

    try:
        page = show(args.folder)
    except FileNotFoundError as exc:
        print(f"error: {exc}")
        return 2
    print(f"page: {page.resolve()} (open it in a browser)")
    return 0


def cmd_dataset(args) -> int:
    from perception.backgrounds import load_backgrounds, load_calibration
    from perception.dataset import DatasetConfig, decoy_names, generate, object_set

    try:
        object_set(args.objects)
        decoy_names(args.decoys)
    except ValueError as exc:
        raise CalibrationError(str(exc)) from None
    if args.mode == "dr":
        from perception.camera import AZURE_KINECT_1280x720
        from perception.dataset import random_backgrounds

        backgrounds, skipped = random_backgrounds(AZURE_KINECT_1280x720, args.capture or 20, args.seed), []
        source = f"domain-randomised: {len(backgrounds)} random-shape backgrounds, objects free in 6D"
    elif args.backgrounds:
        if not args.calibration:
            raise CalibrationError("--backgrounds needs --calibration FILE (OpenCV YAML or JSON with K and distortion)")
        backgrounds, skipped = load_backgrounds(
            args.backgrounds, load_calibration(args.calibration), args.marker_id, args.marker_size
        )
        source = f"photos {args.backgrounds} with {args.calibration}"
    elif args.capture:
        from app.environments import capture_in, capture_source, parse_environments

        environments = parse_environments(args.environments)
        backgrounds, skipped = capture_in(environments, args.capture, args.distance, args.seed)
        source = capture_source(args.capture, args.distance, environments)
    else:
        raise CalibrationError("give --capture N (photos taken in the cell) or --backgrounds DIR --calibration FILE")
    for f, why in skipped:
        print(f"skipped {f}: {why}")
    print(f"backgrounds: {len(backgrounds)} usable, {len(skipped)} skipped ({source})")
    config = DatasetConfig(
        objects=args.objects,
        n=args.n,
        seed=args.seed,
        source=source,
        mode=args.mode,
        placement=_slotting(_region(args.region), args.slot_probability),
        decoys=args.decoys or "",
    )
    summary = generate(args.out, backgrounds, config, skipped, workers=args.workers)
    print(f"dataset: {args.out}: {summary['images_per_split']} images, labels {summary['labels']}")
    print(f"placement: {summary['placement']}; preview: {Path(args.out) / 'preview.png'}")
    return 0


def cmd_dataset_renders(args) -> int:
    from app.cell_renders import RenderConfig, generate

    if args.scenes < 1 or args.views < 1:
        raise CalibrationError(f"--scenes and --views must be at least 1 (got {args.scenes}, {args.views})")
    config = RenderConfig(scenes=args.scenes, views=args.views, seed=args.seed)
    summary = generate(args.out, config, workers=args.workers)
    print(f"renders: {args.out}: {summary['images_per_split']} images, labels {summary['labels']}")
    print(f"skipped scenes: {len(summary['skipped_scenes'])}; preview: {Path(args.out) / 'preview.png'}")
    return 0


def _needs_posenet(what: str):
    try:
        import perception.posenet.train  # noqa: F401
    except ImportError as exc:
        raise PerceptionError(f"{what} needs the posenet extra (pip install -e '.[posenet]'): {exc}") from exc


def cmd_train(args) -> int:
    _needs_posenet("train")
    from perception.posenet.train import TrainConfig, train

    cfg = TrainConfig(
        data=",".join(str(d) for d in args.data),
        preset=args.preset,
        epochs=args.epochs,
        batch=args.batch,
        lr=args.lr,
        patience=args.patience,
        seed=args.seed,
        pretrained=not args.no_pretrained,
        steps_per_epoch=args.steps_per_epoch,
        workers=args.workers,
        time_budget_s=args.time_budget_min * 60 if args.time_budget_min else None,
        init=str(args.init) if args.init else None,
        edge_cut=_probability("--edge-cut", args.edge_cut),
    )
    try:
        result = train(cfg, Path(args.out))
    except (ValueError, FileNotFoundError) as exc:
        raise PerceptionError(str(exc)) from exc
    state = "finished" if result["finished"] else "stopped (re-run the same command to resume)"
    print(
        f"train: {state} after {result['epochs_done']} epochs, {result['elapsed_s'] / 60:.1f} min; "
        f"model: {Path(args.out) / 'model.pt'}, curve: {Path(args.out) / 'training_curve.png'}"
    )
    return 0


def cmd_perceive(args) -> int:
    _needs_posenet("perceive")
    import cv2

    from perception.backgrounds import load_calibration
    from perception.photo import PhotoError, perceive_photos, write_outputs

    if not args.calibration:
        raise CalibrationError("perceive needs --calibration FILE (OpenCV YAML or JSON with K, distortion, size)")
    if Path(args.image).is_dir():  # a folder of photos: served one by one by the files camera
        from perception.camera_backend import CameraError, FilesCamera

        try:
            camera = FilesCamera(args.image, args.calibration)
        except CameraError as exc:
            raise PerceptionError(str(exc)) from exc
        photos = []
        for path in camera.files:
            try:
                frame = camera.frame()
            except CameraError as exc:
                raise PerceptionError(str(exc)) from exc
            photos.append((path, frame.rgb, Path(args.out) / path.stem))
        calibration = camera.intrinsics
    else:
        calibration = load_calibration(args.calibration)
        bgr = cv2.imread(str(args.image), cv2.IMREAD_COLOR)
        if bgr is None:
            raise PerceptionError(f"{args.image}: not a readable image (JPEG, PNG, ...)")
        photos = [(Path(args.image), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), Path(args.out))]
    # where the parts may lie on this table: the crop the network sees (default: where it was trained)
    workspace = None
    if args.region:
        region = _region(args.region)
        workspace = (tuple(region.x), tuple(region.y))
    try:
        results = perceive_photos(
            [rgb for _, rgb, _ in photos],
            calibration,
            args.objects,
            Path(args.checkpoint) if args.checkpoint else None,
            args.marker_id,
            args.marker_size,
            workspace,
            names=[str(path) for path, _, _ in photos],
        )
        for (path, _, out), result in zip(photos, results, strict=True):
            paths = write_outputs(result, out, path.name)
            if len(photos) > 1:
                print(f"{path.name}:")
            for d in result.detections:
                xyz = ", ".join(f"{v * 1000:.1f}" for v in d.pose[:3, 3])
                print(f"{d.label:>15} {d.name or '(ambiguous)':>15}  score {d.score:.2f}  table xyz ({xyz}) mm")
            print("predicates: " + ", ".join(result.predicates))
            print("wrote " + ", ".join(str(p) for p in paths.values()))
    except (PhotoError, FileNotFoundError) as exc:
        raise PerceptionError(str(exc)) from exc
    return 0


def cmd_eval_semantics(args) -> int:
    from perception.bop import atomic_write_json
    from perception.semantics import from_dataset, plot, sweep

    if args.perception == "posenet":
        _needs_posenet("eval semantics --perception posenet")
    try:
        images = from_dataset(
            Path(args.data),
            args.split,
            args.perception,
            Path(args.checkpoint) if args.checkpoint else None,
            noise_mm=args.noise_mm,
            limit=args.limit,
            seed=args.seed,
            edges=not args.no_edges,
        )
    except (ValueError, FileNotFoundError) as exc:
        raise PerceptionError(str(exc)) from exc
    result = sweep(images)
    result.update(
        {
            "data": str(args.data),
            "split": args.split,
            "perception": args.perception,
            "noise_mm": args.noise_mm,
            "checkpoint": args.checkpoint,
            "poses": "truth" if args.perception == "oracle" else "prior" + ("" if args.no_edges else " + edges"),
        }
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "semantics.json", result)
    plot(result, out / "semantics_pr.png", f"button in slot: {args.perception}, {result['images']} images")
    for metric in ("cc", "ads"):
        b = result[metric]["best"]
        print(
            f"{metric.upper():>4}: best F1 {b['f1']:.4f} at {b['threshold_mm']:.0f} mm "
            f"(precision {b['precision']:.3f}, recall {b['recall']:.3f}); sweep {result[metric]['sweep_s']:.2f} s"
        )
    print(
        f"AD-S / CC sweep time: {result['ads_cc_time_ratio']:.1f}x; "
        f"{out / 'semantics.json'}, {out / 'semantics_pr.png'}"
    )
    return 0


def cmd_eval(args) -> int:
    if args.what == "semantics":
        return cmd_eval_semantics(args)
    if not args.checkpoint:
        raise PerceptionError("eval poses needs --checkpoint PATH (model.pt from `teachcell train`)")
    _needs_posenet("eval")
    from perception.posenet.evaluate import evaluate

    try:
        metrics = evaluate(
            Path(args.data),
            Path(args.checkpoint),
            Path(args.out),
            split=args.split,
            limit=args.limit,
            overlays=args.overlays,
        )
    except (ValueError, FileNotFoundError) as exc:
        raise PerceptionError(str(exc)) from exc

    def num(v, fmt: str, scale: float = 1.0) -> str:
        return "-" if v is None else format(v * scale, fmt)

    what = {
        "raw": " (network)",
        "prior": " (support prior: table plane from the marker)",
        "edges": " (prior, edge alignment, rests verified, faces read: what the plugin acts on)",
    }
    for key in ("raw", "prior", "edges"):
        print(f"{key} poses{what[key]}")
        rows = metrics[key]
        for name, m in [*rows["per_class"].items(), ("average", rows["average"] | {"n": metrics["images"]})]:
            print(
                f"{name:>15}: AP {num(m['ap'], '.3f')}  AD-S {num(m['ads_mm'], '.2f')} mm  "
                f"ADD-S {num(m['adds_correct'], '.1f', 100)} %"
                + (f"  ADD {num(m['add_correct'], '.1f', 100)} %" if m.get("add_correct") is not None else "")
                + (f"  (n={m['n']})" if name != "average" else f"  ({m['n']} images)")
            )
    print(f"eval: {Path(args.out) / 'metrics.json'}, {Path(args.out) / 'results.csv'}, overlays in {args.out}")
    return 0


def _generator_options(p) -> None:
    """What every dataset generator takes: where it writes (and resumes), its seed, its processes."""
    p.add_argument("--out", required=True, help="dataset folder (re-run with the same arguments to resume)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")


def _region(text: str):
    """Where objects are placed, in the marker frame: `marker` (+-16 cm around it, the thesis's setup),
    `cell` (the cell's workspace, where solve finds its parts), or `x0,x1,y0,y1` in metres."""
    from app.scene import cell_region
    from perception.placement import PlacementConfig

    if text == "marker":
        return PlacementConfig()
    if text == "cell":
        x, y = cell_region()
        return PlacementConfig(x=x, y=y)
    try:
        x0, x1, y0, y1 = (float(v) for v in text.split(","))
    except ValueError:
        raise SceneError(f"--region {text!r}: give marker, cell, or x0,x1,y0,y1 in metres") from None
    if not (x0 < x1 and y0 < y1):
        raise SceneError(f"--region {text!r}: bounds must increase (x0 < x1, y0 < y1)")
    return PlacementConfig(x=(x0, x1), y=(y0, y1))


def _slotting(placement, probability: float | None):
    """`placement` with each button seated in a free slot at `probability`: raised above the default
    for sets of loaded boards (buttons side by side, one hiding part of the next), the state the
    loop perceives after its insertions."""
    from dataclasses import replace

    if probability is None:
        return placement
    return replace(placement, slot_probability=_probability("--slot-probability", probability))


def _probability(flag: str, value: float) -> float:
    """`value` when it is a probability, else a one-line refusal naming `flag`."""
    if not 0.0 <= value <= 1.0:
        raise SceneError(f"{flag} {value}: give a probability in [0, 1]")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="teachcell", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def scene_args(p):
        p.add_argument("--seed", type=int, default=0, help="seed of the random scene (default 0)")
        p.add_argument("--scene", help="scene YAML file instead of a random scene")
        p.add_argument("--gui", action="store_true", help="open the pybullet window (default: headless)")
        p.add_argument(
            "--sensor",
            action="store_true",
            help="the camera with a real sensor's faults: grey-level noise 2, blur 0.6 px, a distorting lens "
            "in its calibration (default: an ideal pinhole)",
        )

    p = sub.add_parser("cell", help="build a scene and optionally write the camera image")
    scene_args(p)
    p.add_argument("--snapshot", help="write the cell camera's image (PNG) here")
    p.add_argument("--save-scene", help="write the scene description (YAML) here")
    p.set_defaults(func=cmd_cell)

    def perception_args(p, default: str):
        p.add_argument(
            "--perception", default=default, help=f"perception plugin: oracle, posenet, or auto (default {default})"
        )
        p.add_argument("--noise-mm", type=float, default=0.0, help="oracle: pose noise sigma, mm")
        p.add_argument("--noise-deg", type=float, default=0.0, help="oracle: rotation noise sigma, degrees")
        p.add_argument("--dropout", type=float, default=0.0, help="oracle: probability a detection is dropped")
        p.add_argument(
            "--hide-faces",
            action="store_true",
            help="oracle: red and arrow buttons read as unknown_button unless held up to the camera",
        )
        p.add_argument("--checkpoint", help="posenet: model.pt from `teachcell train` (default: the shipped one)")
        p.add_argument("--no-prior", action="store_true", help="posenet: raw network poses, no support prior")
        p.add_argument("--no-refine", action="store_true", help="posenet: no edge alignment after the prior")
        p.add_argument("--domain-dir", help="folder of skills.yaml and domain.pddl (default domains/buttons)")

    p = sub.add_parser("teach", help="carry out demonstrations and learn PDDL actions from them")
    p.add_argument("--demo", action="append", help="demo YAML file (repeatable)")
    p.add_argument("--gui", action="store_true", help="kinesthetic teaching: drag the arm in the pybullet window")
    p.add_argument("--scene", help="scene YAML for --gui (default: random scene --seed)")
    p.add_argument("--fresh", action="store_true", help="replace the learned actions instead of adding to them")
    p.add_argument("--record-dir", default="out/teach", help="where recordings go (default out/teach)")
    p.add_argument("--seed", type=int, default=0, help="scene seed for --gui and perception noise seed (default 0)")
    perception_args(p, "oracle")
    p.set_defaults(func=cmd_teach)

    p = sub.add_parser("solve", help="perceive, plan with the learned actions, and execute a goal")
    p.add_argument(
        "--goal", action="append", default=[], help="goal atom, e.g. 'is_button_in_slot(red_button, board3_slot2)'"
    )
    scene_args(p)
    perception_args(p, "auto")
    p.add_argument("--planner", default="pyperplan", help="pyperplan (default) or fast-downward-opt (extra [fd])")
    p.add_argument("--max-replans", type=int, default=3, help="re-plans allowed after a failed action (default 3)")
    p.add_argument(
        "--calibration-error",
        type=float,
        nargs=2,
        metavar=("MM", "DEG"),
        help="posenet: the robot is told the table marker's pose this far off its truth in the table's plane "
        "(a direction and a sense of turn drawn from --seed)",
    )
    p.add_argument("--report", help="write the JSON report here")
    p.add_argument("--tree-png", help="write the behaviour tree as PNG here (needs graphviz)")
    p.add_argument(
        "--record",
        metavar="DIR",
        help="record the episode: perception overlays, trees, plans, a GIF, the robot's command stream",
    )
    p.add_argument(
        "--inject",
        action="append",
        default=[],
        metavar="KIND@STEP[:VALUE]",
        help="inject a fault (repeatable): jam, drop, nudge, miss, noise or stick at the STEP-th plan action",
    )
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("objects", help="your own objects: add a mesh to the user catalogue, or list them")
    osub = p.add_subparsers(dest="action", required=True)
    a = osub.add_parser("add", help="add a mesh (OBJ/STL/PLY) with its resting poses, BOP model and preview")
    a.add_argument("name", help="object name: lower-case letters, digits and _")
    a.add_argument("--mesh", required=True, help="OBJ, STL or PLY file")
    a.add_argument("--unit", required=True, help="the mesh file's length unit: m, cm, mm or in")
    a.add_argument("--texture", help="texture image (the mesh must carry UVs)")
    a.add_argument("--symmetry", default="none", help="none (default), z, zN (N-fold about z) or x2")
    a.add_argument("--rgba", default="0.7,0.7,0.72,1", help="colour when untextured (default grey)")
    a.add_argument("--mass", type=float, help="kg (default: volume x 1200 kg/m^3)")
    a.add_argument("--force", action="store_true", help="replace an object of the same name")
    osub.add_parser("list", help="the objects in the user catalogue ($TEACHCELL_OBJECTS)")
    p.set_defaults(func=cmd_objects)

    p = sub.add_parser("show", help="a recorded episode (solve --record DIR) as one HTML page")
    p.add_argument("folder", help="the folder given to solve --record")
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("dataset", help="augmented-reality 6D pose datasets in the BOP format")
    dsub = p.add_subparsers(dest="dataset_command", required=True)
    g = dsub.add_parser("generate", help="photos of the table + placed, rendered objects -> BOP dataset")
    g.add_argument(
        "--objects",
        default="buttons",
        help="object set (buttons, screws), catalogue objects, or both joined by + (default buttons)",
    )
    g.add_argument(
        "--mode",
        default="ar",
        choices=["ar", "dr"],
        help="ar: objects on the photographed table (default); dr: fully rendered, free in 6D",
    )
    g.add_argument(
        "--capture",
        type=int,
        help="take N background photos in the cell around the marker (with --mode dr: N random-shape backgrounds)",
    )
    g.add_argument(
        "--distance",
        default="near",
        help="capture distance: near (~28 cm), far (~49 cm), mixed, or cell (around the cell's own camera)",
    )
    g.add_argument(
        "--environments",
        default="0",
        help="rooms the captured photos are taken in: 0 (the cell, default), 0-3, 10,11 ... (app/environments.py)",
    )
    g.add_argument(
        "--region",
        default="marker",
        help="placement region in the marker frame: marker (+-16 cm, default), cell (the cell's workspace), "
        "or x0,x1,y0,y1 (m)",
    )
    g.add_argument(
        "--decoys",
        default="",
        help="catalogue objects placed and rendered but never labelled, comma-separated (e.g. m6x30_hex,m8x50_socket)",
    )
    g.add_argument(
        "--slot-probability",
        type=float,
        help="chance each button is seated in a free slot of a placed board (default: the placement's 0.4)",
    )
    g.add_argument("--backgrounds", help="folder of real photos of the table with the marker")
    g.add_argument("--calibration", help="calibration of those photos (OpenCV YAML or JSON: K, distortion)")
    g.add_argument("--marker-id", type=int, default=0, help="ArUco id (DICT_4X4_50) in the photos (default 0)")
    g.add_argument("--marker-size", type=float, default=0.06, help="marker black side, m (default 0.06)")
    g.add_argument("--n", type=int, default=100, help="images to generate (default 100)")
    _generator_options(g)
    g.set_defaults(func=cmd_dataset)
    r = dsub.add_parser(
        "renders", help="labelled full cell renders (physics-settled scenes, simulator-truth labels) -> BOP dataset"
    )
    r.add_argument("--scenes", type=int, default=100, help="seeded random cell scenes (default 100)")
    r.add_argument("--views", type=int, default=4, help="camera poses per scene, around the cell camera (default 4)")
    _generator_options(r)
    r.set_defaults(func=cmd_dataset_renders)

    p = sub.add_parser("train", help="train a posenet preset on a BOP dataset (resumes when re-run)")
    p.add_argument(
        "--data",
        required=True,
        nargs="+",
        help="BOP dataset folder(s) from `teachcell dataset generate`; several train one network on all "
        "(same objects; each image cropped to its own set's region)",
    )
    p.add_argument("--preset", default="lite", help="phi0 (512 px, thesis), lite (CPU, table ROI) or tiny (tests)")
    p.add_argument("--out", required=True, help="run folder: checkpoints, model.pt, history, training curve")
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--patience", type=int, default=3, help="epochs without improvement before lr x0.2")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-pretrained", action="store_true", help="do not seed Lite0 with its ImageNet weights")
    p.add_argument("--steps-per-epoch", type=int, help="batches an epoch (default: the whole training split)")
    p.add_argument("--workers", type=int, default=1, help="data-loading processes")
    p.add_argument("--time-budget-min", type=float, help="stop after this many minutes; re-run to go on")
    p.add_argument(
        "--init", help="go on from this checkpoint's weights (e.g. the shipped one; same preset and classes)"
    )
    p.add_argument(
        "--edge-cut",
        type=float,
        default=0.0,
        help="chance a training image has one or two borders moved in by 5-25 %% (more parts cut by the "
        "image's edge, as near setups see them; default 0)",
    )
    p.set_defaults(func=cmd_train)

    p = sub.add_parser(
        "perceive", help="a photo (or a folder of them) + calibration -> detections, BOP19 CSV, predicates, overlay"
    )
    p.add_argument("image", help="photo (any camera) showing the table's marker, or a folder of photos")
    p.add_argument("--calibration", help="its calibration (OpenCV YAML or JSON: K, distortion, width, height)")
    p.add_argument("--objects", default="buttons", help="object set: buttons (default) or screws")
    p.add_argument("--checkpoint", help="posenet model.pt (default: the shipped one)")
    p.add_argument("--out", default="perceived", help="output folder (default ./perceived)")
    p.add_argument("--marker-id", type=int, default=0)
    p.add_argument("--marker-size", type=float, default=0.06, help="marker black side, m")
    p.add_argument(
        "--region",
        help="where parts may lie, in the marker frame: marker (+-16 cm), cell (the cell's workspace) or "
        "x0,x1,y0,y1 (m); default: the region the checkpoint was trained on",
    )
    p.set_defaults(func=cmd_perceive)

    p = sub.add_parser(
        "eval",
        help="poses: a posenet checkpoint's AP, AD-S, ADD-S, ADD, BOP19 CSV, overlays; "
        "semantics: slot-state precision/recall over thresholds (CC and AD-S)",
    )
    p.add_argument("what", nargs="?", default="poses", choices=["poses", "semantics"])
    p.add_argument("--data", required=True, help="BOP dataset folder")
    p.add_argument("--checkpoint", help="model.pt from `teachcell train` (semantics: default the shipped one)")
    p.add_argument("--perception", default="posenet", help="semantics: posenet or oracle (the dataset's true poses)")
    p.add_argument("--noise-mm", type=float, default=0.0, help="semantics with oracle: pose noise sigma, mm")
    p.add_argument(
        "--no-edges", action="store_true", help="semantics with posenet: support prior only, no edge alignment"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="folder for metrics.json, results.csv and overlays")
    p.add_argument("--split", default="test")
    p.add_argument("--limit", type=int, help="at most this many images")
    p.add_argument("--overlays", type=int, default=8, help="overlay images to write")
    p.set_defaults(func=cmd_eval)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (
        SceneError,
        VocabularyError,
        DemoError,
        LibraryError,
        PerceptionError,
        PlannerError,
        FaultError,
        CalibrationError,
        ObjectError,
    ) as exc:
        print(f"teachcell: error: {exc}", file=sys.stderr)
        return 2
