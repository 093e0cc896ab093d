"""The shipped checkpoint form: half-precision weights plus the config, nothing else.

Half precision halves the file that ships (6.7 MB for `lite`) at no measurable cost to the poses;
every reader (the predictor, `train --init`, the benchmarks) must turn the weights back into float
before use, so writing and reading the form live in one place. Files load with `weights_only=True`.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch


def atomic_save(obj, path: Path) -> None:
    """A reader never meets half a file: a kill mid-write leaves the old file in place."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    tmp.replace(path)


def save_shipped(state: dict, config: dict, path: Path) -> None:
    atomic_save(
        {"model": {k: v.half() if v.is_floating_point() else v for k, v in state.items()}, "config": config}, path
    )


def load_shipped(path: Path) -> tuple[dict, dict]:
    """(float weights, config) of a shipped checkpoint; integer buffers keep their type."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"posenet checkpoint {path} does not exist")
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    weights = {k: v.float() if v.is_floating_point() else v for k, v in ckpt["model"].items()}
    return weights, ckpt.get("config", {})
