"""Files written so that a reader, or a run killed half-way, never sees half of one.

The data goes to a hidden temporary beside the target (named by the process, so parallel workers never
share one) and is renamed over the target, which the file system does in one step.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def write_text(path: Path, text: str) -> None:
    write_bytes(path, text.encode())


def write_json(path: Path, data: Any, indent: int | None = 2) -> None:
    """JSON the way every report here is written: numpy scalars as numbers, a closing newline."""
    write_text(path, json.dumps(data, indent=indent, default=float) + "\n")
