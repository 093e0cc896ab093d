"""Environments: the same cell in other rooms (table top, light), for training data whose backgrounds
come from one place or from several, and test photos from rooms no net has seen.

Environment 0 is the cell as built; every other k is a seeded other room, the same k always the same.
A background capture spread over environments takes its share of photos in each, the first with the
capture's own seed, so `--environments 0` gives exactly the photos (and skip reasons) a plain capture
gives.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

from app.cell import Cell
from app.scene import LookSpec, SceneError, SceneSpec
from perception.backgrounds import Background, capture

# table tops of other rooms: light and dark wood, grey laminate, white melamine, a blue-grey mat, a black bench
_TOPS = (
    (0.78, 0.62, 0.43),
    (0.38, 0.26, 0.18),
    (0.55, 0.56, 0.58),
    (0.86, 0.85, 0.82),
    (0.25, 0.33, 0.38),
    (0.16, 0.16, 0.17),
)


def environment(k: int) -> LookSpec:
    """Environment `k`: 0 is the cell as built; every other k a seeded other room (table top colour and
    grain, light direction), the same k always the same room."""
    if k == 0:
        return LookSpec()
    rng = np.random.default_rng([k, 77])
    base = np.clip(np.asarray(_TOPS[(k - 1) % len(_TOPS)]) + rng.uniform(-0.05, 0.05, 3), 0.05, 0.95)
    light = (float(rng.uniform(-0.9, 0.9)), float(rng.uniform(-0.9, 0.9)), 1.0)
    return LookSpec(tuple(float(c) for c in base), float(rng.uniform(0.25, 0.9)), k, light)


def parse_environments(text: str) -> list[int]:
    """`0`, `0-3`, `10,11,12` or `1-3,7` -> the environment numbers, in order, each once."""
    out: list[int] = []
    for part in (p.strip() for p in str(text).split(",") if p.strip()):
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m or (m.group(2) and int(m.group(2)) < int(m.group(1))):
            raise SceneError(f"--environments {text!r}: give numbers and ranges like 0, 0-3 or 10,11,12")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        out += [k for k in range(lo, hi + 1) if k not in out]
    if not out:
        raise SceneError(f"--environments {text!r}: no environment named; e.g. 0 (the cell) or 0-3")
    return out


def capture_in(
    environments: list[int], n: int, distance: str, seed: int
) -> tuple[list[Background], list[tuple[str, str]]]:
    """`n` background photos of the empty table shared out over `environments` (the first ones get one
    more when it does not divide), each room photographed as `perception.backgrounds.capture` does."""
    backgrounds, skipped = [], []
    for j, k in enumerate(environments):
        share = n // len(environments) + (1 if j < n % len(environments) else 0)
        if not share:
            continue
        with Cell(replace(SceneSpec(seed=seed, placements=()), look=environment(k))) as cell:
            got, why = capture(cell, share, distance, seed=seed + 1000 * k)
        backgrounds += got
        skipped += [(f"environment {k}: {f}" if len(environments) > 1 else f, reason) for f, reason in why]
    return backgrounds, skipped


def capture_source(n: int, distance: str, environments: list[int]) -> str:
    """How a capture's photos were taken, for the dataset's record."""
    rooms = f", environments {','.join(map(str, environments))}" if environments != [0] else ""
    return f"captured in the cell: {n} photos, {distance}{rooms}"
