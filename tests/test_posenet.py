"""posenet: metrics on hand-made cases, the 6DoF augmentation against masks, a tiny preset that
learns, resumable training, checkpoints that load with weights_only, evaluation files, the plugin."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="posenet extra not installed")

from app.cell import Cell  # noqa: E402
from app.cli import main  # noqa: E402
from app.scene import SceneSpec  # noqa: E402
from domains import pose as P  # noqa: E402
from perception import bop  # noqa: E402
from perception.backgrounds import capture  # noqa: E402
from perception.dataset import DatasetConfig, generate  # noqa: E402
from perception.metrics import add, adi, average_precision, match_detections  # noqa: E402
from perception.placement import PlacementConfig  # noqa: E402
from perception.posenet.data import (  # noqa: E402
    MEAN,
    SCALE_RANGE,
    STD,
    ClassInfo,
    PoseDataset,
    class_info,
    collate,
    read_split,
    region_box,
)
from perception.posenet.geometry import Warp, box_corners, project, roi_warp  # noqa: E402
from perception.posenet.loss import posenet_loss  # noqa: E402
from perception.posenet.model import PoseNet  # noqa: E402
from perception.posenet.presets import PRESETS  # noqa: E402
from perception.posenet.train import TrainConfig, initial_weights, train  # noqa: E402

CELL_REGION = PlacementConfig(x=(0.05, 0.31), y=(0.09, 0.57))


def _small_set(folder, distance: str, photos: int, seed: int, placement: PlacementConfig):
    """Twelve AR images on a few photos the cell camera takes at `distance` (three or more: a split each)."""
    with Cell(SceneSpec(seed=0, placements=())) as cell:
        backgrounds, skipped = capture(cell, photos, distance, seed=seed - 2)
    assert not skipped
    generate(folder, backgrounds, DatasetConfig(n=12, seed=seed, placement=placement))
    return folder


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return _small_set(tmp_path_factory.mktemp("posenet_ds"), "cell", 4, 5, CELL_REGION)


@pytest.fixture(scope="module")
def run(data, tmp_path_factory):
    out = tmp_path_factory.mktemp("posenet_run")
    cfg = TrainConfig(
        data=str(data), preset="tiny", epochs=2, batch=2, steps_per_epoch=3, workers=0, pretrained=False, val_images=2
    )
    result = train(cfg, out, log=lambda *_: None)
    return out, cfg, result


def test_symmetric_object_turned_by_its_symmetry_scores_zero_and_a_shift_scores_its_size():
    pts = np.asarray(bop.model_mesh("board3").vertices)
    turned = P.rot_z(np.pi)  # the board's 180-degree symmetry
    assert adi(pts, turned, np.zeros(3), np.eye(3), np.zeros(3)) < 1e-5  # 0.01 mm: the hole polygons' vertices
    assert add(pts, turned, np.zeros(3), np.eye(3), np.zeros(3)) > 0.03  # ADD does see the turn
    corners = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.02, 0.02) for z in (0.0, 0.03)])
    shift = np.array([0.001, 0.0, 0.0])
    assert adi(corners, np.eye(3), shift, np.eye(3), np.zeros(3)) == pytest.approx(0.001)
    assert add(corners, np.eye(3), shift, np.eye(3), np.zeros(3)) == pytest.approx(0.001)


def test_adds_turns_the_estimate_by_the_parts_symmetries_and_keeps_its_error():
    """1000 points drawn at random on a part do not map onto each other under its symmetry, so ADD-S
    among them alone reads a perfect estimate turned by it as 1-3 mm off. Turned back by the part's
    own symmetry it reads zero, and an estimate that is off reads its error as before."""
    classes = ClassInfo(("board3", "red_button", "arrow_button"), (1, 2, 3), (0.17, 0.04, 0.04), (True, True, False))
    points = classes.points(1000, seed=1).astype(float)
    symmetries = [bop.symmetries(name) for name in classes.names]
    eye, zero, shift = np.eye(3), np.zeros(3), np.array([0.001, 0.0005, 0.0])
    for c, turn in ((0, np.pi), (1, 0.6)):  # the board's half turn; the button about its axis
        R = P.rot_z(turn)
        assert adi(points[c], R, zero, eye, zero) > 0.0008  # the sampled points' floor
        assert adi(points[c], R, zero, eye, zero, symmetries[c]) < 1e-6
        off = adi(points[c], eye, shift, eye, zero)  # the error itself, unturned
        assert off > 0.0003
        assert adi(points[c], R, shift, eye, zero, symmetries[c]) == pytest.approx(off, abs=2e-5)
    # the arrow's design breaks its body's symmetry: its turn stays an error
    assert adi(points[2], P.rot_z(0.6), zero, eye, zero, symmetries[2]) > 0.0008


def test_average_precision_and_greedy_matching_on_hand_made_boxes():
    gt = np.array([[0, 0, 10, 10], [20, 20, 30, 30]])
    pred = np.array([[0, 0, 10, 10], [50, 50, 60, 60], [21, 21, 30, 30]])
    taken = match_detections(pred, np.array([0.9, 0.8, 0.7]), gt)
    assert taken == [0, -1, 1]
    # ranked: TP, FP, TP with 2 truths -> envelope 1.0 up to recall 0.5, then 2/3 up to 1.0
    assert average_precision([0.9, 0.8, 0.7], [True, False, True], 2) == pytest.approx(0.5 + 0.5 * 2 / 3)
    assert average_precision([], [], 3) == 0.0


def test_6dof_augmentation_keeps_model_points_in_the_warped_mask(data):
    classes = class_info(data)
    frames = read_split(data, "train", classes)
    rng = np.random.default_rng(0)
    checked = 0
    for f in frames[:4]:
        scene = f.rgb_path.parent.parent
        warp = roi_warp(
            f.K,
            f.T_cam_table,
            ((0.0, 0.36), (0.06, 0.6), (0, 0.07)),
            (256, 384),
            rot=float(rng.uniform(-3, 3)),
            scale=float(rng.uniform(*SCALE_RANGE)),
        )
        K2 = warp.K(f.K)
        for g, inst in enumerate(f.instances):
            if inst.visible < 0.9:
                continue
            mask = cv2.imread(str(scene / "mask" / f"{f.im:06d}_{g:06d}.png"), cv2.IMREAD_GRAYSCALE)
            # one input pixel of tolerance: the warp halves the image, so a 12-px button's rim is a pixel
            warped = cv2.dilate(warp.image(mask, (256, 384)), np.ones((3, 3), np.uint8)) > 0
            R, t = warp.pose(inst.R, inst.t)
            pts = np.asarray(bop.model_mesh(classes.names[inst.cls]).sample(300, seed=1))
            uv = np.round(project(K2, np.r_[np.c_[R, t], [[0, 0, 0, 1]]], pts)).astype(int)
            ok = (uv[:, 0] >= 0) & (uv[:, 0] < 384) & (uv[:, 1] >= 0) & (uv[:, 1] < 256)
            if ok.mean() < 0.99:
                continue
            assert warped[uv[:, 1], uv[:, 0]].mean() > 0.98, (f.rgb_path, g)
            back_R, back_t = warp.unpose(R, t)
            assert np.allclose(back_R, inst.R) and np.allclose(back_t, inst.t)
            checked += 1
    assert checked >= 6


def test_tiny_preset_loss_falls_on_a_batch(data):
    torch.manual_seed(0)
    classes = class_info(data)
    preset = PRESETS["tiny"]
    ds = PoseDataset(data, "train", preset, classes, augment=False)
    batch = collate([ds[0], ds[1]])
    model = PoseNet(preset, len(classes.names), load_pretrained=False)
    points = torch.from_numpy(classes.points(preset.model_points))
    sym = torch.tensor(classes.symmetric)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses, point_mm = [], []
    for _ in range(20):
        parts = posenet_loss(model(batch["image"]), batch, model.anchors, model.strides, points, sym)
        opt.zero_grad()
        parts["loss"].backward()
        opt.step()
        losses.append(parts["loss"].item())
        point_mm.append(parts["transformation_mm"])
    assert parts["positives"] > 0
    assert losses[-1] < 0.4 * losses[0], losses
    assert point_mm[-1] < 0.3 * point_mm[0], point_mm  # the pose heads learn, not just the classifier


def test_training_writes_checkpoints_that_load_weights_only_and_resumes(run, tmp_path):
    out, cfg, result = run
    assert result["finished"] and result["epochs_done"] == 2
    for name in ("model.pt", "last.pt", "history.json", "training_curve.png"):
        assert (out / name).exists(), name
    ckpt = torch.load(out / "model.pt", weights_only=True)
    assert isinstance(ckpt["config"]["tilt_calibration"], dict)  # measured on val at export: ready to ship
    assert ckpt["config"]["preset"]["name"] == "tiny" and all(
        v.dtype == torch.float16 for v in ckpt["model"].values() if v.is_floating_point()
    )
    assert len(json.loads((out / "history.json").read_text())) == 2
    # a run stopped by its time budget mid-epoch goes on from there when re-run
    stop = TrainConfig(**{**cfg.__dict__, "time_budget_s": 1e-9})
    part = train(stop, tmp_path / "r", log=lambda *_: None)
    assert not part["finished"] and torch.load(tmp_path / "r" / "last.pt", weights_only=True)["state"]["batch"] == 1
    rest = train(cfg, tmp_path / "r", log=lambda *_: None)
    assert rest["finished"] and rest["epochs_done"] == 2
    # a finished run given more epochs goes on from its last epoch, not from the start
    more = train(TrainConfig(**{**cfg.__dict__, "epochs": 3}), tmp_path / "r", log=lambda *_: None)
    assert more["finished"] and more["epochs_done"] == 3
    assert [h["epoch"] for h in json.loads((tmp_path / "r" / "history.json").read_text())] == [1, 2, 3]
    with pytest.raises(ValueError, match="other settings"):
        train(TrainConfig(**{**cfg.__dict__, "lr": 1e-3}), tmp_path / "r", log=lambda *_: None)


def test_training_goes_on_from_a_shipped_checkpoints_weights(run, tmp_path):
    out, cfg, _ = run
    shipped = torch.load(out / "model.pt", weights_only=True)["model"]
    # lr 0: the one step taken moves no weight, so the run starts exactly where the checkpoint ended
    still = TrainConfig(**{**cfg.__dict__, "epochs": 1, "steps_per_epoch": 1, "lr": 0.0, "init": str(out / "model.pt")})
    train(still, tmp_path / "go_on", log=lambda *_: None)
    weights = torch.load(tmp_path / "go_on" / "last.pt", weights_only=True)["model"]
    convs = [k for k, v in shipped.items() if k.endswith(".weight") and v.dim() == 4]
    assert convs and all(torch.equal(weights[k], shipped[k].float()) for k in convs)
    fresh = TrainConfig(**{**still.__dict__, "init": None})
    train(fresh, tmp_path / "fresh", log=lambda *_: None)
    other = torch.load(tmp_path / "fresh" / "last.pt", weights_only=True)["model"]
    assert not all(torch.equal(other[k], shipped[k].float()) for k in convs)
    names = json.loads(json.dumps(torch.load(out / "model.pt", weights_only=True)["config"]["classes"]["names"]))
    with pytest.raises(ValueError, match="preset 'tiny'"):
        initial_weights(out / "model.pt", "lite", names)
    with pytest.raises(ValueError, match="classes"):
        initial_weights(out / "model.pt", "tiny", names[:-1])
    with pytest.raises(FileNotFoundError, match="no such checkpoint"):
        initial_weights(tmp_path / "none.pt", "tiny", names)


def test_a_fine_tuned_comparison_arm_records_its_start_and_is_not_kept_for_another(run, data, tmp_path):
    """`bench/near_far.py --init`: an arm kept from an earlier run must have started where this one
    asks, or a fine-tune would be reported as a from-ImageNet arm (and the reverse)."""
    from bench.common import train_arm

    out, _, _ = run
    arm = tmp_path / "arm"
    first = train_arm(data, arm, samples=8, epochs=1, preset="tiny", init=out / "model.pt")
    assert first["init"] == str(out / "model.pt") and "train_minutes" in first
    stamp = (arm / "model.pt").stat().st_mtime_ns
    assert train_arm(data, arm, samples=8, epochs=1, preset="tiny", init=out / "model.pt") == first
    assert (arm / "model.pt").stat().st_mtime_ns == stamp  # kept, not trained again
    with pytest.raises(ValueError, match="other settings"):  # the run folder holds the fine-tune's state
        train_arm(data, arm, samples=8, epochs=1, preset="tiny")


def test_a_comparison_bench_takes_a_trained_base_arm_or_a_start_to_fine_tune_both_from(tmp_path):
    """`bench/decoys.py` and `bench/environments.py`: `--plain-run` (the variant gets its settings) and
    `--init` (both arms fine-tuned) are two ways to fix the compute; given both, or neither, the bench
    cannot tell which comparison is meant and says so in one line, before any training."""
    from bench.common import arm_parser, comparison_nets

    p = arm_parser("decoys", "plain", "AR dataset without decoys", "decoy", str(tmp_path))
    data = (("plain", "no decoys", tmp_path / "a"), ("decoy", "decoys", tmp_path / "b"))
    for argv in ([], ["--plain-run", str(tmp_path), "--init", str(tmp_path / "x.pt")]):
        args = p.parse_args(["--plain", str(tmp_path), *argv])
        with pytest.raises(SystemExit, match="give --plain-run .* or --init .*, not both or neither"):
            comparison_nets(args, *data, "decoys")
    args = p.parse_args(["--plain", str(tmp_path), "--init", str(tmp_path / "x.pt")])
    with pytest.raises(SystemExit, match=r"decoys: --init .*x\.pt: no such checkpoint \(e\.g\. .*cell_lite\.pt\)"):
        comparison_nets(args, *data, "decoys")
    assert not any(tmp_path.iterdir())  # nothing trained, nothing made


def test_part_shaped_training_decoys_are_user_objects_unlike_every_test_look_alike(tmp_path, monkeypatch):
    """`bench/decoys.py --train-decoys shapes`: the question is whether part-shaped objects in training
    teach a net to turn down look-alikes it never saw, so no training shape may be a test look-alike or a
    part in another name: each differs from all of them in colour."""
    from bench.decoys import LOOKALIKES, TRAIN_SHAPES, lookalike_objects
    from domains import user_objects
    from domains.buttons.catalogue import CATALOGUE

    monkeypatch.setenv("TEACHCELL_OBJECTS", str(tmp_path))  # lookalike_objects points it at its folder
    assert lookalike_objects(tmp_path / "objects", TRAIN_SHAPES).split(",") == list(TRAIN_SHAPES)
    others = [v[2] for v in LOOKALIKES.values()] + [getattr(s, "rgba", None) or s.body_rgba for s in CATALOGUE.values()]
    for name, (_, _, rgba, _) in TRAIN_SHAPES.items():
        assert user_objects.load(name) is not None  # in the catalogue the dataset generator reads
        assert min(np.abs(np.subtract(rgba, o)[:3]).max() for o in others) > 0.2, name
    assert not set(TRAIN_SHAPES) & set(LOOKALIKES)


@pytest.fixture(scope="module")
def near_data(tmp_path_factory):
    """A second set at the near distance, its parts around the marker: another region than `data`'s."""
    around_marker = PlacementConfig(x=(-0.1, 0.1), y=(-0.1, 0.1))
    return _small_set(tmp_path_factory.mktemp("posenet_near"), "near", 3, 6, around_marker)


def test_one_network_trains_on_two_datasets_each_image_cropped_to_its_own_region(data, near_data, tmp_path):
    """One net for two camera distances learns from both sets at once; a near image framed by the far
    set's region would show the network parts at a scale neither set has."""
    from perception.posenet.data import DatasetError, dataset_roots, same_classes

    classes = class_info(data)
    preset = PRESETS["tiny"]
    both = PoseDataset([data, near_data], "train", preset, classes, augment=False)
    alone = PoseDataset(near_data, "train", preset, classes, augment=False)
    far_only = PoseDataset(data, "train", preset, classes, augment=False)
    assert len(both) == len(far_only) + len(alone)
    k = len(far_only)  # the first near frame in the joint set
    assert np.array_equal(both[k]["image"], alone[0]["image"]) and np.array_equal(both[k]["K"], alone[0]["K"])
    forced = PoseDataset([data, near_data], "train", preset, classes, augment=False, box=far_only.frames[0].roi_box)
    assert not np.allclose(forced[k]["K"], alone[0]["K"])  # one box for all would frame it otherwise
    assert dataset_roots(f"{data},{near_data}") == [data, near_data]

    cfg = TrainConfig(
        data=f"{data},{near_data}", preset="tiny", epochs=1, batch=2, steps_per_epoch=2, workers=0,
        pretrained=False, val_images=4,
    )  # fmt: skip
    result = train(cfg, tmp_path / "joint", log=lambda *_: None)
    assert result["finished"]
    ckpt = torch.load(tmp_path / "joint" / "model.pt", weights_only=True)
    assert tuple(map(tuple, ckpt["config"]["roi_box"])) == far_only.frames[0].roi_box  # the first set's crop

    other = tmp_path / "other" / "models"
    other.mkdir(parents=True)
    info = json.loads((data / "models" / "models_info.json").read_text())
    info.pop(sorted(info)[0])
    (other / "models_info.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="need the same objects"):
        same_classes([data, other.parent])


def test_an_edge_cut_pads_the_image_as_its_edge_and_asks_only_for_what_stays_in_view(near_data, monkeypatch):
    """With its borders moved in, a training image is padded beyond them as the warp pads beyond the
    real edge; each target box lies inside what is left; a part cut too far is ignored, not taught as
    background; without augmentation nothing changes."""
    from perception.posenet.data import GREY, edge_cut, fill_outside

    rng = np.random.default_rng(4)
    for _ in range(50):
        x0, y0, x1, y1 = edge_cut((720, 1280), rng)
        assert 0 <= x0 < x1 <= 1280 and 0 <= y0 < y1 <= 720
        moved = [x0 / 1280, y0 / 720, 1 - x1 / 1280, 1 - y1 / 720]
        assert 1 <= sum(m > 0 for m in moved) <= 2 and max(moved) <= 0.25 + 1e-3
    img = np.full((10, 20, 3), 7, np.uint8)
    filled = fill_outside(img, (5, 2, 20, 10))
    assert (filled[:, :5] == GREY).all() and (filled[:2] == GREY).all() and (filled[2:, 5:] == 7).all()

    classes = class_info(near_data)
    preset = PRESETS["lite"]
    monkeypatch.setattr("perception.posenet.data.colour_augment", lambda img, rng: img)  # geometry alone
    plain = PoseDataset(near_data, "train", preset, classes, augment=False, edge_cut=1.0)
    cut = PoseDataset(near_data, "train", preset, classes, augment=True, edge_cut=1.0)
    whole = PoseDataset(near_data, "train", preset, classes, augment=True, edge_cut=0.0)
    unaugmented = PoseDataset(near_data, "train", preset, classes, augment=False)
    assert np.array_equal(plain[0]["image"], unaugmented[0]["image"])
    grey = (np.array(GREY[::-1], np.float32) - MEAN) / STD  # the padding's RGB after normalisation
    area = {"cut": 0.0, "whole": 0.0}  # of the target boxes: the moved edges cut and take out parts
    padded_samples = 0
    for epoch in range(3):
        cut.set_epoch(epoch)
        whole.set_epoch(epoch)
        for i in range(len(cut)):
            s = cut[i]
            padded = np.isclose(s["image"], grey[:, None, None], atol=0.02).all(0)
            padded_samples += padded.mean() > 0.01  # a moved border the crop reaches is padding
            for b in s["boxes"]:  # every target is mostly in the unpadded part of the input
                x0, y0, x1, y1 = np.round(b).astype(int)
                assert padded[max(y0, 0) : y1, max(x0, 0) : x1].mean() < 0.5
            for key, sample in (("cut", s), ("whole", whole[i])):
                b = sample["boxes"]
                area[key] += float(((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])).sum())
    assert area["cut"] < 0.9 * area["whole"], area
    assert padded_samples >= 1.5 * len(cut)
    monkeypatch.setattr("perception.posenet.data.EDGE_CUT_RANGE", (0.3, 0.5))  # deep cuts: some part half out
    ignored = sum(len(cut[i]["ignore"]) for i in range(len(cut)))
    assert ignored > 0


def test_an_ignored_part_is_neither_target_nor_background():
    """The focal loss gets no gradient from the anchors over a part too cut to ask for, and does from
    those elsewhere: the network is not taught that the part is not there."""
    from perception.posenet.anchors import NEGATIVE_IOU, box_iou

    preset = PRESETS["tiny"]
    model = PoseNet(preset, 2, load_pretrained=False).eval()
    with torch.no_grad():
        out = model(torch.zeros(1, 3, *preset.input_hw))
    out = {k: v.detach().clone().requires_grad_(k == "cls") for k, v in out.items()}
    ignored = torch.tensor([[40.0, 40.0, 72.0, 72.0]])
    batch = {
        "K": torch.eye(3)[None] * 100,
        "cls": torch.tensor([[0]]),
        "R": torch.eye(3)[None, None],
        "t": torch.tensor([[[0.0, 0.0, 0.5]]]),
        "boxes": torch.tensor([[[4.0, 4.0, 20.0, 20.0]]]),
        "ignore": [ignored],
    }
    points, sym = torch.zeros(2, 10, 3), torch.tensor([False, False])
    posenet_loss(out, batch, model.anchors, model.strides, points, sym)["loss"].backward()
    grad = out["cls"].grad[0].abs().sum(-1)
    over = box_iou(model.anchors, ignored).max(1).values >= NEGATIVE_IOU
    assert over.any() and (grad[over] == 0).all()
    assert (grad[~over] > 0).float().mean() > 0.9
    batch["ignore"] = [torch.zeros(0, 4)]
    out["cls"].grad = None
    posenet_loss(out, batch, model.anchors, model.strides, points, sym)["loss"].backward()
    assert (out["cls"].grad[0].abs().sum(-1)[over] > 0).all()  # without it they are background


def test_eval_writes_metrics_csv_and_overlays(run, data, tmp_path, capsys):
    out, _, _ = run
    assert (
        main(
            [
                "eval",
                "--data",
                str(data),
                "--checkpoint",
                str(out / "model.pt"),
                "--out",
                str(tmp_path),
                "--overlays",
                "2",
            ]
        )
        == 0
    )
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics["raw"]["per_class"]) == set(class_info(data).names)
    assert metrics["images"] == len(read_split(data, "test", class_info(data)))
    assert (tmp_path / "results.csv").read_text().startswith("scene_id,im_id,obj_id,score,R,t,time")
    assert len(list((tmp_path / "overlays").glob("*.png"))) == 2
    assert "average: AP" in capsys.readouterr().out
    assert sum(kind["n"] for kind in metrics["acting_misses"].values()) >= 1
    # every false positive is counted once, under the part it was taken for
    mistaken_as = metrics["false_positives_per_image_as"]
    assert set(mistaken_as) <= set(class_info(data).names)
    assert sum(mistaken_as.values()) == pytest.approx(metrics["false_positives_per_image"])


def test_acting_misses_sort_each_instance_by_where_it_lies_and_how_it_failed():
    from perception.posenet.evaluate import acting_misses

    classes = ClassInfo(("part",), (1,), (0.1,), (False,))  # diameter 100 mm: correct below 10 mm
    rows = [
        {"gt_cls": 0, "pred_cls": 0, "cut": True, "visible": 0.5, "adi_edges": 0.002},
        {"gt_cls": 0, "pred_cls": -1, "cut": True, "visible": 0.4},  # no detection matched
        {"gt_cls": 0, "pred_cls": 0, "cut": False, "visible": 0.6, "adi_edges": 0.02},  # occluded, 20 mm off
        {"gt_cls": 0, "pred_cls": 0, "cut": False, "visible": 0.97, "adi_edges": 0.009},
        {"gt_cls": -1, "pred_cls": 0, "score": 0.9},  # a detection of nothing: not an instance
    ]
    assert acting_misses(rows, classes) == {
        "cut": {"n": 2, "undetected": 1, "pose": 0},
        "occluded": {"n": 1, "undetected": 0, "pose": 1},
        "clear": {"n": 1, "undetected": 0, "pose": 0},
    }


def test_train_refuses_a_folder_that_is_not_a_dataset(tmp_path, capsys):
    assert main(["train", "--data", str(tmp_path), "--preset", "tiny", "--out", str(tmp_path / "o")]) == 2
    assert "models_info.json" in capsys.readouterr().err


def test_warp_inverse_maps_input_pixels_back():
    K = np.array([[600.0, 0, 640], [0, 600, 360], [0, 0, 1]])
    w = Warp(np.array([[0.5, 0, -10], [0, 0.5, -5], [0, 0, 1]]), rot=0.3, scale=1.1, centre=(640, 360))
    p = np.array([0.05, -0.02, 0.5])
    R, t = w.pose(np.eye(3), p)
    uv = project(w.K(K), np.eye(4), t[None])[0]
    uv0 = project(K, np.eye(4), p[None])[0]
    assert np.allclose(w.matrix @ np.r_[uv0, 1], np.r_[uv, 1], atol=0.05)


def test_a_close_camera_looking_along_the_table_frames_only_the_region_inside_the_image():
    """The region's near corners of a camera 20 cm above the table looking along it project far below
    the image; framing them too would shrink a part to a few input pixels."""
    from perception.camera import look_at

    K = np.array([[612.95, 0, 635.21], [0, 612.92, 367.68], [0, 0, 1]])
    T_cam_table = np.linalg.inv(look_at((-0.05, 0.0, 0.2), (0.25, 0.0, 0.0)))
    box, out_hw, hw = region_box((-0.19, 0.19), (-0.19, 0.19)), (256, 384), (720, 1280)
    px = project(K, T_cam_table, box_corners(box))
    assert px[:, 1].max() > 4 * hw[0]  # the premise: the region reaches far beyond the image
    whole = roi_warp(K, T_cam_table, box, out_hw)
    clipped = roi_warp(K, T_cam_table, box, out_hw, image_hw=hw)
    # the input holds the image's part of the region, filling it
    (u0, v0), (u1, v1) = _framed(clipped.matrix, K, T_cam_table, box, hw)
    assert min(u0, v0) > -2 and u1 < out_hw[1] + 2 and v1 < out_hw[0] + 2
    assert max((u1 - u0) / out_hw[1], (v1 - v0) / out_hw[0]) > 0.9
    assert whole.A[0, 0] < 0.2 * clipped.A[0, 0]
    # a region wholly inside the image is framed as before
    far = np.linalg.inv(look_at((-0.3, 0.0, 0.6), (0.0, 0.0, 0.0)))
    assert np.allclose(roi_warp(K, far, box, out_hw, image_hw=hw).A, roi_warp(K, far, box, out_hw).A)


# -- the plugin's own reasoning, on constructed detections --------------------------------------------
from domains.buttons.catalogue import BOARDS, BUTTONS  # noqa: E402
from perception.posenet.plugin import PosenetPerception  # noqa: E402
from perception.posenet.resting import prior_poses, slot_rule, support_prior  # noqa: E402


def _camera_over_table() -> np.ndarray:
    """Table-frame pose of a camera 45 cm away looking down at 50 degrees (OpenCV axes)."""
    from perception.camera import look_at

    return look_at((0.45, 0.0, 0.35), (0.15, 0.0, 0.0))


def test_support_prior_puts_a_part_on_the_table_along_its_ray():
    T_table_cam = _camera_over_table()
    spec = BOARDS["board3"]
    true = P.make((0.15, 0.02, spec.size[2] / 2), P.rot_z(0.4))
    ray = true[:3, 3] - T_table_cam[:3, 3]
    wrong = true.copy()
    wrong[:3, 3] = T_table_cam[:3, 3] + ray * 1.03  # 3 % too deep: about 1.4 cm, the network's typical error
    wrong[:3, :3] = P.rot_x(np.radians(4)) @ wrong[:3, :3]  # and tilted
    fixed = support_prior("board3", wrong, T_table_cam)
    assert np.linalg.norm(fixed[:3, 3] - true[:3, 3]) < 1e-9
    assert np.allclose(fixed[:3, 2], [0, 0, 1]) and np.isclose(np.arctan2(fixed[1, 0], fixed[0, 0]), 0.4, atol=0.01)
    # a button on its side is put on its side: the catalogue's resting tilt and height, the seen yaw
    side = next(r for r in BUTTONS["red_button"].resting_poses if r.name == "side")
    lying = P.make((0.15, 0.02, 0.03), P.rot_z(1.0) @ P.rot_x(np.radians(5)) @ side.pose[:3, :3])
    snapped = support_prior("red_button", lying, T_table_cam)
    assert np.isclose(snapped[2, 3], side.pose[2, 3]) and np.allclose(
        snapped[:3, :3], P.rot_z(1.0) @ side.pose[:3, :3], atol=0.05
    )


def test_a_button_on_a_detected_slot_is_snapped_to_its_seat():
    T_table_cam = _camera_over_table()
    board = P.make((0.15, 0.0, BOARDS["board2"].size[2] / 2), P.rot_z(0.2))
    slot = BOARDS["board2"].slot_poses(board)["board2_slot1"]
    seated = BUTTONS["red_button"].seated_pose(slot)
    seen = seated.copy()  # 2 cm too deep along its ray, a little off sideways, tilted
    seen[:3, 3] = T_table_cam[:3, 3] + (seated[:3, 3] - T_table_cam[:3, 3]) * 1.05 + [0.002, -0.002, 0]
    seen[:3, :3] = P.rot_x(np.radians(8)) @ seen[:3, :3]
    _, out = prior_poses(["board2", "red_button"], [0.9, 0.8], [board, seen], T_table_cam)
    assert np.linalg.norm(out[1][:3, 3] - seated[:3, 3]) < 1e-9
    on_table = prior_poses(["red_button"], [0.8], [seen], T_table_cam)[1][0]  # no board seen: on the table
    assert np.isclose(on_table[2, 3], BUTTONS["red_button"].height / 2)
    # read as lying down (the network's tilt at 70 deg): on its side it would lie inside the board, so seated
    lying = seen.copy()
    lying[:3, :3] = P.rot_x(np.radians(70)) @ seated[:3, :3]
    _, out = prior_poses(["board2", "red_button"], [0.9, 0.8], [board, lying], T_table_cam)
    assert np.linalg.norm(out[1][:3, 3] - seated[:3, 3]) < 1e-9
    # the same reading beside the board stays lying on the table
    beside = lying.copy()
    beside[:3, 3] += board[:3, :3] @ np.array([0.0, 0.06, 0.0])  # 6 cm across the board's 6 cm width
    _, out = prior_poses(["board2", "red_button"], [0.9, 0.8], [board, beside], T_table_cam)
    assert out[1][2, 3] < BUTTONS["red_button"].height / 2


def test_boards_follow_the_world_frame_slot_rule():
    flipped = P.make((0.4, 0.0, 0.01), P.rot_z(np.radians(170)))
    fixed = slot_rule(flipped)
    assert fixed[0, 0] > 0 and np.isclose(np.degrees(np.arctan2(fixed[1, 0], fixed[0, 0])), -10.0)
    assert np.allclose(fixed[:3, 3], flipped[:3, 3])


def test_unknown_buttons_are_named_by_elimination_or_left_ambiguous():
    plugin = PosenetPerception.__new__(PosenetPerception)
    pose = P.make((0.4, 0.1, 0.011))
    inventory = ("board3", "red_button", "arrow_button")
    one = plugin._name([("red_button", 0.9, pose), ("unknown_button", 0.8, pose @ P.make((0.1, 0, 0)))], inventory)
    assert {d.name for d in one} == {"red_button", "arrow_button"}
    two = plugin._name([("unknown_button", 0.9, pose), ("unknown_button", 0.8, pose @ P.make((0.1, 0, 0)))], inventory)
    assert [d.name for d in two] == [None, None] and {d.label for d in two} == {"unknown_button"}
    # a second detection of an object the inventory holds once is dropped, the better one kept
    dup = plugin._name([("red_button", 0.5, pose), ("red_button", 0.9, pose @ P.make((0.1, 0, 0)))], inventory)
    assert len(dup) == 1 and dup[0].score == 0.9


def test_an_inventory_object_seen_nowhere_is_taken_at_its_best_weak_reading():
    from perception.posenet.plugin import recall_inventory
    from perception.posenet.predict import PoseDetection

    def det(label, score):
        return PoseDetection(label, score, np.zeros(4), np.eye(3), np.array([0.0, 0.0, 0.5]))

    found = [det("board3", 0.9), det("red_button", 0.2), det("red_button", 0.25), det("board3", 0.2)]
    found += [det("arrow_button", 0.18), det("safety_button", 0.22)]
    kept = recall_inventory(found, 0.3, ("board3", "red_button", "arrow_button"))
    # board3 is seen strongly (its weak twin is dropped); red's best weak reading and arrow's are taken;
    # the safety button is not in the inventory, so its weak reading is not
    assert [(d.label, d.score) for d in kept] == [("board3", 0.9), ("red_button", 0.25), ("arrow_button", 0.18)]
    # board2 read as a second board3 while the inventory's board2 is not seen strongly: it is board2, and
    # the weak board2 reading elsewhere is not taken; with board2 seen, a second board3 stays a duplicate
    boards = [det("board3", 0.98), det("board3", 0.67), det("board2", 0.21)]
    assert [(d.label, d.score) for d in recall_inventory(boards, 0.3, ("board2", "board3"))] == [
        ("board3", 0.98),
        ("board2", 0.67),
    ]
    both = recall_inventory([*boards, det("board2", 0.5)], 0.3, ("board2", "board3"))
    assert sorted((d.label, d.score) for d in both) == [("board2", 0.5), ("board3", 0.67), ("board3", 0.98)]


def test_a_look_alike_read_under_the_other_ones_name_is_recalled_unnamed():
    """The arrow seated beside the safety button read as a second red at 0.24, the real red strong
    across the table: recalled as `unknown_button` for its face to name; not a weak twin overlapping
    the strong red, and not while a part is held."""
    from perception.posenet.plugin import recall_inventory
    from perception.posenet.predict import PoseDetection

    def det(label, score, x):
        return PoseDetection(label, score, np.array([x, 300.0, x + 40.0, 350.0]), np.eye(3), np.array([0.0, 0.0, 0.5]))

    inventory = ("board3", "red_button", "arrow_button", "safety_button")
    found = [det("red_button", 0.95, 400.0), det("safety_button", 0.98, 700.0), det("red_button", 0.24, 900.0)]
    kept = recall_inventory(found, 0.3, inventory)
    assert [(d.label, d.score) for d in kept][-1] == ("unknown_button", 0.24)
    twin = [*found[:2], det("red_button", 0.24, 405.0)]  # over the strong red's box: its duplicate
    assert all(d.label != "unknown_button" for d in recall_inventory(twin, 0.3, inventory))
    assert all(d.label != "unknown_button" for d in recall_inventory(found, 0.3, inventory, held="red_button"))
    # a strong unnamed look-alike already stands for the missing one
    unnamed = recall_inventory([*found, det("unknown_button", 0.6, 100.0)], 0.3, inventory)
    assert [d.label for d in unnamed].count("unknown_button") == 1
    # the arrow's own weak reading, where there is one, is taken as the arrow instead
    own = recall_inventory([*found, det("arrow_button", 0.12, 100.0)], 0.3, inventory)
    assert [d.label for d in own][-1] == "arrow_button" and all(d.label != "unknown_button" for d in own)


def test_a_button_seated_behind_the_safety_button_is_still_found():
    """The shipped network scores a small button seated behind the safety button in the two-slot board
    (half its head in view) at 0.12: the inventory recall takes it and seats it, so the state after
    the insertion is the true one (bench/solve three, seeds 12 and 58, found no plan without it)."""
    from dataclasses import replace

    from app.executor import observe
    from app.scene import Placement, random_scene
    from perception.posenet.plugin import PosenetPerception, default_checkpoint
    from perception.scene import SceneManager

    scene = random_scene(12, allow_side=False, slot_probability=0.0)
    seats = {"red_button": "board2_slot1", "safety_button": "board2_slot2"}
    placements = tuple(Placement(p.name, slot=seats[p.name]) if p.name in seats else p for p in scene.placements)
    scene = replace(scene, placements=placements)
    plugin = PosenetPerception(default_checkpoint())
    with Cell(scene) as cell:
        obs = observe(cell)
        state = {str(a) for a in SceneManager(obs.inventory).state(plugin.perceive(obs))}
    assert "is_button_in_slot(red_button, board2_slot1)" in state, sorted(state)
    assert "is_button_in_slot(safety_button, board2_slot2)" in state


class _NoTruth:
    """A cell stand-in for the truth source: any question about object poses fails the test."""

    def __getattr__(self, item):
        raise AssertionError(f"posenet asked the simulator for {item!r}")


def _framed(warp: list, K, T_cam_table, box, hw=(720, 1280)) -> tuple[np.ndarray, np.ndarray]:
    """Where the part of the region `box` inside an image of size `hw` lands in the input."""
    px = project(K, T_cam_table, box_corners(box))
    lo, hi = np.maximum(px.min(0), 0), np.minimum(px.max(0), [hw[1] - 1, hw[0] - 1])
    px = np.c_[[lo, hi], np.ones(2)] @ np.asarray(warp).T
    return px[:, :2].min(0), px[:, :2].max(0)


def test_a_network_that_crops_frames_the_setups_region_not_the_one_it_learned(run, data):
    """The crop is what keeps parts at the scale the network learned whatever the camera's distance,
    but only if it frames where the parts are: a dataset's own region, the cell's workspace."""
    from perception.plugin import Observation
    from perception.posenet.predict import Predictor

    out, _, _ = run
    predictor = Predictor(out / "model.pt")
    f = read_split(data, "test", predictor.classes)[0]
    assert f.roi_box == region_box(CELL_REGION.x, CELL_REGION.y) == predictor.roi_box
    rgb = cv2.cvtColor(cv2.imread(str(f.rgb_path)), cv2.COLOR_BGR2RGB)
    around_marker = ((-0.16, 0.16), (-0.16, 0.16))
    h, w = predictor.preset.input_hw
    for box in (predictor.roi_box, region_box(*around_marker)):
        _, timing = predictor.predict(rgb, f.K, f.T_cam_table, roi_box=box)
        lo, hi = _framed(timing["warp"], f.K, f.T_cam_table, box)
        assert np.all(lo > -2) and hi[0] < w + 2 and hi[1] < h + 2  # all of the region seen in the input
        assert max((hi[0] - lo[0]) / w, (hi[1] - lo[1]) / h) > 0.9  # and filling it
    with Cell(SceneSpec(seed=0, placements=())) as cell:
        frame = cell.render()
        seen = dict(image=frame.rgb, intrinsics=cell.scene.camera.intrinsics, camera_pose=cell.camera_pose)
    plugin = PosenetPerception(out / "model.pt")
    plugin.perceive(Observation(inventory=(), workspace=around_marker, **seen))
    last = plugin.last
    lo, hi = _framed(last["timing"]["warp"], last["intrinsics"].K, last["marker_camera"], region_box(*around_marker))
    assert np.all(lo > -2) and max((hi[0] - lo[0]) / w, (hi[1] - lo[1]) / h) > 0.9


def test_posenet_sees_only_the_observation(run):
    out, _, _ = run
    from perception.plugin import Observation

    with Cell(SceneSpec(seed=0, placements=())) as cell:
        frame = cell.render()
        obs = Observation(
            inventory=(), image=frame.rgb, intrinsics=cell.scene.camera.intrinsics, camera_pose=cell.camera_pose
        )
    plugin = PosenetPerception(out / "model.pt")
    dets = plugin.perceive(obs, _NoTruth())
    assert isinstance(dets, list) and plugin.last["marker_camera"].shape == (4, 4)
    hidden = Observation(
        inventory=(), image=np.zeros_like(frame.rgb), intrinsics=obs.intrinsics, camera_pose=obs.camera_pose
    )
    plugin.perceive(hidden)  # the marker hidden for a moment: the table last seen from this pose holds
    assert plugin.last["marker_seen"] is False
    with pytest.raises(ValueError, match="cannot frame the table"):
        PosenetPerception(out / "model.pt").perceive(hidden)  # never seen: no table


def test_a_hidden_marker_leaves_the_fixed_cameras_table_as_all_its_markers_framed_it(run):
    """A marker the arm hides for a frame: that frame keeps the table the four markers framed (better
    pinned than the three left: one marker is 4.7 mm off at the workspace), and the next frame finds
    all four again. Before, the frame's three were cached as where to look, and every later frame
    (bench/solve.py: later episodes too) solved the table from those three alone."""
    out, _, _ = run
    from dataclasses import replace

    from app.executor import observe
    from app.scene import random_scene
    from perception.aruco import find_markers

    with Cell(random_scene(0)) as cell:
        obs = observe(cell)
    plugin = PosenetPerception(out / "model.pt")
    plugin.perceive(obs)
    every, framed = sorted(plugin.last["marker_ids"]), plugin.last["marker_camera"]
    assert len(every) == 4
    corners = find_markers(obs.image)[every[1]]
    covered = obs.image.copy()
    x0, y0 = (corners.min(axis=0) - 4).astype(int)
    x1, y1 = (corners.max(axis=0) + 4).astype(int)
    covered[y0:y1, x0:x1] = 128  # grey over one marker, as a finger over it
    plugin.perceive(replace(obs, image=covered))
    assert sorted(plugin.last["marker_ids"]) == [i for i in every if i != every[1]]
    assert np.allclose(plugin.last["marker_camera"], framed)
    plugin.perceive(obs)
    assert sorted(plugin.last["marker_ids"]) == every


def test_resting_pose_choice_weighs_the_network_tilt_by_its_measured_calibration():
    from perception.posenet.resting import resting_pose_of

    spec = BUTTONS["safety_button"]
    read = P.rot_x(np.radians(66.0))  # the side pose's tilt, as the network reads it
    assert resting_pose_of(spec, read).name == "side"  # a trusted tilt: lying down
    uninformative = {"upright": (32.5, 30.6), "side": (35.2, 31.4)}  # the shipped network's, measured
    assert resting_pose_of(spec, read, uninformative).name == "upright"  # the catalogue's prior decides
    assert resting_pose_of(BOARDS["board3"], P.rot_x(np.radians(150))).name == "flat"  # one way to rest


def test_onnx_engine_runs_the_checkpoints_own_network(run, tmp_path):
    """The exported graph must be the trained network: same outputs as torch, one graph per checkpoint."""
    from domains.meshes import cache_dir
    from perception.posenet.predict import Predictor

    out, _, _ = run
    graph = Predictor(out / "model.pt", engine="onnxruntime")
    eager = Predictor(out / "model.pt", engine="torch")
    x = np.random.default_rng(0).normal(size=(1, 3, *eager.preset.input_hw)).astype(np.float32)
    a, b = graph.engine(x), eager.engine(x)
    assert set(a) == set(b) == {"cls", "box", "rot", "trans"}
    for key in a:
        assert torch.allclose(a[key], b[key], atol=1e-4), key
    assert graph.engine.graph.parent == cache_dir("onnx") and graph.engine.graph.exists()
    # another checkpoint (its own weights) gets its own graph, never a stale one
    other = torch.load(out / "model.pt", weights_only=True)
    other["model"] = {k: v + 0.01 if v.is_floating_point() else v for k, v in other["model"].items()}
    torch.save(other, tmp_path / "other.pt")
    moved = Predictor(tmp_path / "other.pt", engine="onnxruntime")
    assert moved.engine.graph != graph.engine.graph
    assert not torch.allclose(moved.engine(x)["cls"], a["cls"])
    image = np.zeros((720, 1280, 3), np.uint8)
    K = np.array([[600.0, 0, 640], [0, 600, 360], [0, 0, 1]])
    T = np.eye(4)
    T[2, 3] = 0.6
    assert graph.predict(image, K, T)[1]["engine"] == "onnxruntime"
    with pytest.raises(ValueError, match="unknown posenet engine 'tensorrt'; available: auto, onnxruntime, torch"):
        Predictor(out / "model.pt", engine="tensorrt")


def test_a_streamed_camera_gets_each_frames_detections_as_one_at_a_time_with_the_next_looked_at_meanwhile():
    """`stream` overlaps the next frame's network with this frame's table rules, and must change
    nothing: three cell scenes, the middle one with its markers covered (the table remembered from the
    frame before frames it, so frames must be looked at in order), give the detections `perceive`
    gives one at a time; and the second frame's look starts before the first frame's reading ends."""
    import threading
    from dataclasses import replace

    from app.executor import observe
    from app.scene import random_scene
    from perception.aruco import find_markers
    from perception.posenet.plugin import PosenetPerception, default_checkpoint

    frames = []
    for seed in (3, 5):
        with Cell(random_scene(seed, allow_side=False)) as cell:
            frames.append(observe(cell))
    covered = frames[1].image.copy()
    for corners in find_markers(covered).values():
        x0, y0 = (corners.min(axis=0) - 4).astype(int)
        x1, y1 = (corners.max(axis=0) + 4).astype(int)
        covered[y0:y1, x0:x1] = 128
    frames.insert(1, replace(frames[1], image=covered))

    one_at_a_time = PosenetPerception(default_checkpoint())
    expected = [one_at_a_time.perceive(f) for f in frames]
    assert one_at_a_time.last["marker_seen"] and len(expected[1]) > 0

    streamed = PosenetPerception(default_checkpoint())
    events, lock = [], threading.Lock()

    def logged(method, name):
        def call(look_or_obs, *rest):
            with lock:
                events.append((name, "start"))
            out = method(look_or_obs, *rest)
            with lock:
                events.append((name, "end"))
            return out

        return call

    streamed._look = logged(streamed._look, "look")
    streamed._read = logged(streamed._read, "read")
    got = list(streamed.stream(frames))
    assert len(got) == len(frames)
    for want, have in zip(expected, got, strict=True):
        assert [(d.label, d.name, d.score) for d in want] == [(d.label, d.name, d.score) for d in have]
        for a, b in zip(want, have, strict=True):
            assert np.allclose(a.pose, b.pose, atol=1e-9)
    assert events.index(("look", "start"), 2) < events.index(("read", "end"))  # frame 2 looked at meanwhile
