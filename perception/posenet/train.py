"""`teachcell train`: fit a posenet preset to a BOP dataset, resumably.

Adam at 1e-4, ReduceLROnPlateau x0.2 on the validation loss with a configurable patience and a
floor of 1e-7, as the thesis. `last.pt` is rewritten (atomically) every few minutes and at every
epoch's end, so a killed run re-run with the same arguments goes on from the batch it reached, with
the same sample order (each epoch's permutation comes from [seed, epoch]). Every epoch also leaves
`epoch_NNN.pt`; `model.pt` is the best epoch by validation loss, in half precision: the file that
ships and that `eval` and the plugin load (with `weights_only=True`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from perception.posenet.checkpoint import atomic_save, load_shipped, save_shipped
from perception.posenet.data import PoseDataset, collate, dataset_roots, roi_box, same_classes
from perception.posenet.loss import posenet_loss
from perception.posenet.model import PoseNet
from perception.posenet.presets import preset as get_preset

KEEP_EPOCHS = 2  # epoch checkpoints kept besides last.pt and model.pt


@dataclass
class TrainConfig:
    data: str  # a dataset folder, or several joined by commas (trained together, see data.dataset_roots)
    preset: str = "lite"
    epochs: int = 40
    batch: int = 8
    lr: float = 1e-4
    min_lr: float = 1e-7
    patience: int = 3
    seed: int = 0
    pretrained: bool = True
    steps_per_epoch: int | None = None  # None: the whole training split
    val_images: int | None = 200
    workers: int = 1
    save_every_s: float = 300.0
    time_budget_s: float | None = None  # stop (resumably) after this much training time
    init: str | None = None  # start from this checkpoint's weights (fresh optimiser): training goes on
    edge_cut: float = 0.0  # chance a training image has borders moved in (data.EDGE_CUT_RANGE): more cut parts


def _device() -> torch.device:
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _to(batch: dict, dev) -> dict:
    # channels-last images meet the channels-last network (`train`): on this CPU a training step of
    # the lite preset takes 1.2-1.4 s instead of 1.9 s (oneDNN's depthwise kernels want NHWC)
    return {
        k: (v.to(dev, memory_format=torch.channels_last) if k == "image" else v.to(dev)) if torch.is_tensor(v) else v
        for k, v in batch.items()
    }


def evaluate_loss(model, loader, points, symmetric, dev) -> float:
    model.eval()
    total, n = 0.0, 0
    with torch.no_grad():
        for batch in loader:
            batch = _to(batch, dev)
            parts = posenet_loss(model(batch["image"]), batch, model.anchors, model.strides, points, symmetric)
            total += parts["loss"].item() * batch["image"].shape[0]
            n += batch["image"].shape[0]
    model.train()
    return total / max(1, n)


def plot_curves(history: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [h["epoch"] for h in history]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ax[0].plot(ep, [h["train_loss"] for h in history], "o-", label="train")
    ax[0].plot(ep, [h["val_loss"] for h in history], "s-", label="validation")
    ax[0].set_xlabel("epoch")
    ax[0].set_ylabel("loss")
    ax[0].set_yscale("log")
    ax[0].legend()
    ax[1].plot(ep, [h["train_transformation_mm"] for h in history], "o-", label="train point error (mm)")
    ax[1].set_xlabel("epoch")
    ax[1].set_ylabel("transformation loss (mm)")
    ax2 = ax[1].twinx()
    ax2.plot(ep, [h["lr"] for h in history], "k--", label="lr")
    ax2.set_yscale("log")
    ax2.set_ylabel("learning rate")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)


def calibrate(path: Path, data: str | Path | list, limit: int | None = 200) -> dict:
    """Store in an exported checkpoint how far its predicted tilt can be trusted, measured on the
    validation split (`evaluate.tilt_calibration`): the support prior reads it to choose a resting pose,
    so every `model.pt` carries its own and no later hand step is needed to ship one."""
    from perception.posenet.evaluate import tilt_calibration
    from perception.posenet.predict import Predictor

    calibration = tilt_calibration(Predictor(path, engine="torch"), data, "val", limit)
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    ckpt["config"]["tilt_calibration"] = calibration
    atomic_save(ckpt, path)
    return calibration


def initial_weights(path: Path, preset_name: str, names) -> dict:
    """Weights of an earlier checkpoint to go on from: a shipped network trained within one time budget
    keeps learning under the next one without its optimiser state (which the shipped form drops). The
    preset and the classes must be the ones trained now, or the heads would not fit."""
    if not path.exists():
        raise FileNotFoundError(f"--init {path}: no such checkpoint")
    weights, cfg = load_shipped(path)
    had = cfg.get("preset", {}).get("name")
    if had != preset_name:
        raise ValueError(f"--init {path}: trained with preset {had!r}, this run uses {preset_name!r}")
    had_names = list(cfg.get("classes", {}).get("names", []))
    if had_names != list(names):
        raise ValueError(f"--init {path}: classes {had_names} differ from the data's {list(names)}")
    return weights


def train(cfg: TrainConfig, out: Path, log=print) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    preset = get_preset(cfg.preset)
    roots = dataset_roots(cfg.data)
    classes = same_classes(roots)
    # the crop a checkpoint falls back on where the caller names no region: its (first) dataset's
    box = roi_box(roots[0]) if preset.roi else None
    model_config = {"preset": preset.to_dict(), "classes": classes.to_dict(), "roi_box": box, "train": asdict(cfg)}
    torch.manual_seed(cfg.seed)
    dev = _device()
    # each frame is cropped to its own dataset's region (PoseDataset without a box)
    train_set = PoseDataset(roots, "train", preset, classes, augment=True, seed=cfg.seed, edge_cut=cfg.edge_cut)
    val_set = PoseDataset(roots, "val", preset, classes, augment=False, seed=cfg.seed)
    if cfg.val_images and len(val_set) > cfg.val_images:
        keep = np.random.default_rng(cfg.seed).choice(len(val_set), cfg.val_images, replace=False)
        val_set.frames = [val_set.frames[i] for i in sorted(keep)]
    val_loader = torch.utils.data.DataLoader(val_set, batch_size=cfg.batch, collate_fn=collate, num_workers=0)
    model = PoseNet(preset, len(classes.names), load_pretrained=cfg.pretrained and preset.pretrained)
    model = model.to(dev, memory_format=torch.channels_last)
    if cfg.init:
        model.load_state_dict(initial_weights(Path(cfg.init), preset.name, classes.names))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.2, patience=cfg.patience, min_lr=cfg.min_lr)
    points = torch.from_numpy(classes.points(preset.model_points)).to(dev)
    symmetric = torch.tensor(classes.symmetric, device=dev)
    state = {"epoch": 0, "batch": 0, "history": [], "best_val": float("inf"), "elapsed_s": 0.0, "running": {}}
    last = out / "last.pt"
    if last.exists():
        ckpt = torch.load(last, map_location=dev, weights_only=True)
        # what may change between sittings: the time budget, the loader's workers, and the number of
        # epochs (a finished run given more goes on with its optimiser and schedule where they were)
        # (a run saved before a setting existed had that setting's default)
        free = {"time_budget_s": None, "workers": None, "epochs": None}
        if asdict(TrainConfig(**ckpt["config"]["train"])) | free != asdict(cfg) | free:
            raise ValueError(f"{out} holds a run with other settings; use a new --out or the same arguments")
        model.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        sched.load_state_dict(ckpt["scheduler"])
        state = ckpt["state"]
        log(f"resuming {out}: epoch {state['epoch'] + 1}, batch {state['batch']}")

    def save(path: Path) -> None:
        atomic_save(
            {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(),
                "state": state,
                "config": model_config,
            },
            path,
        )

    n = len(train_set)
    steps = cfg.steps_per_epoch or max(1, n // cfg.batch)
    started = time.monotonic() - state["elapsed_s"]
    last_save = time.monotonic()
    stopped = False
    model.train()
    while state["epoch"] < cfg.epochs and not stopped:
        epoch = state["epoch"]
        train_set.set_epoch(epoch)
        order = np.random.default_rng([cfg.seed, epoch]).permutation(max(n, steps * cfg.batch)) % n
        order = order[: steps * cfg.batch]
        rest = order[state["batch"] * cfg.batch :]
        sampler = torch.utils.data.BatchSampler(rest.tolist(), cfg.batch, drop_last=False)
        loader = torch.utils.data.DataLoader(
            train_set, batch_sampler=sampler, collate_fn=collate, num_workers=cfg.workers, persistent_workers=False
        )
        run = state["running"] or {"loss": 0.0, "focal": 0.0, "box": 0.0, "transformation_mm": 0.0, "n": 0}
        bar = tqdm(loader, total=len(sampler), desc=f"epoch {epoch + 1}/{cfg.epochs}", leave=False, mininterval=2.0)
        for batch in bar:
            batch = _to(batch, dev)
            parts = posenet_loss(model(batch["image"]), batch, model.anchors, model.strides, points, symmetric)
            opt.zero_grad()
            parts["loss"].backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            run["loss"] += parts["loss"].item()
            for k in ("focal", "box", "transformation_mm"):
                run[k] += parts[k]
            run["n"] += 1
            state["batch"] += 1
            state["running"] = run
            state["elapsed_s"] = time.monotonic() - started
            bar.set_postfix(loss=f"{run['loss'] / run['n']:.3f}", mm=f"{run['transformation_mm'] / run['n']:.1f}")
            if time.monotonic() - last_save > cfg.save_every_s:
                save(last)
                last_save = time.monotonic()
            if cfg.time_budget_s and state["elapsed_s"] > cfg.time_budget_s:
                stopped = True
                break
        if stopped and state["batch"] < steps:
            save(last)
            log(f"time budget reached at epoch {epoch + 1}, batch {state['batch']}/{steps}: re-run to resume")
            break
        val = evaluate_loss(model, val_loader, points, symmetric, dev)
        sched.step(val)
        k = max(1, run["n"])
        state["history"].append(
            {
                "epoch": epoch + 1,
                "train_loss": run["loss"] / k,
                "train_focal": run["focal"] / k,
                "train_box": run["box"] / k,
                "train_transformation_mm": run["transformation_mm"] / k,
                "val_loss": val,
                "lr": opt.param_groups[0]["lr"],
                "elapsed_s": state["elapsed_s"],
                "samples": (epoch + 1) * steps * cfg.batch,
            }
        )
        log(
            f"epoch {epoch + 1}: train {run['loss'] / k:.4f} (points {run['transformation_mm'] / k:.1f} mm), "
            f"val {val:.4f}, lr {opt.param_groups[0]['lr']:.1e}"
        )
        state["epoch"], state["batch"], state["running"] = epoch + 1, 0, {}
        if val < state["best_val"]:
            state["best_val"] = val
            # calibrated before it takes model.pt's place, so a run killed in between leaves no model.pt
            # without its calibration (a resumed run exports again only on the next better epoch)
            fresh = out / ".model.uncalibrated.pt"
            save_shipped(model.state_dict(), model_config | {"epoch": epoch + 1, "val_loss": val}, fresh)
            calibrate(fresh, cfg.data, limit=cfg.val_images)
            fresh.replace(out / "model.pt")
        save(out / f"epoch_{epoch + 1:03d}.pt")
        for old in sorted(out.glob("epoch_*.pt"))[:-KEEP_EPOCHS]:
            old.unlink()
        save(last)
        from perception.bop import atomic_write_json

        atomic_write_json(out / "history.json", state["history"])
        plot_curves(state["history"], out / "training_curve.png")
    return {
        "epochs_done": state["epoch"],
        "history": state["history"],
        "elapsed_s": state["elapsed_s"],
        "finished": state["epoch"] >= cfg.epochs,
        "out": str(out),
    }
