"""The perception plugin interface and its registry (Python entry points, group `teachcell.perception`).

A plugin turns an observation (what a real robot has: the camera frame, its calibration, joint angles,
finger width, what the executor believes it holds) into detections: a class, a world-frame pose and a
score per object. Plugins are looked up by name and imported only when chosen, so choosing `oracle`
never imports torch; a plugin that fails to import is reported with the reason, never skipped.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, Protocol

import numpy as np

GROUP = "teachcell.perception"


@dataclass(frozen=True)
class Detection:
    """One located object. `name` is the inventory object it is, when perception can tell."""

    label: str  # class: a catalogue object name, or "unknown_button" for an undecided look-alike
    pose: np.ndarray = field(compare=False)  # object pose in the world frame (4x4)
    score: float = 1.0
    name: str | None = None


@dataclass(frozen=True)
class Observation:
    """Everything a plugin may use. `image` is None for plugins that do not look (the oracle)."""

    inventory: tuple[str, ...]  # the objects declared in the scene file
    image: np.ndarray | None = None
    intrinsics: Any = None
    camera_pose: np.ndarray | None = None  # world pose of the camera (from the marker / calibration)
    joint_angles: np.ndarray | None = None
    finger_width: float = 0.0
    believed_held: str | None = None
    time: float = 0.0
    # world pose of the table's marker as the scene file declares it (a fact of the cell's layout, like
    # the inventory): learned perception puts the table where the scene says and the camera where the
    # marker in the image says, so a marker depth error moves parts sideways instead of off the table
    marker_pose: np.ndarray | None = None
    # every marker the scene file declares, the table's first: (id, black side m, world pose)
    markers: tuple = ()
    # where the cell lets parts lie, ((x0, x1), (y0, y1)) m in the table marker's frame: a fact of the
    # layout, so a network that crops to a region frames the cell's, not the one it was trained on
    workspace: tuple | None = None


class TruthSource(Protocol):
    """Simulator truth, offered only to plugins that declare `uses_simulator_truth` (the oracle)."""

    def pose(self, name: str) -> np.ndarray: ...


class PerceptionError(RuntimeError):
    """A plugin that cannot be found or loaded; the message lists the available ones."""


class Perception(ABC):
    name: str = "base"
    description: str = ""
    uses_simulator_truth: bool = False

    @abstractmethod
    def perceive(self, observation: Observation, truth: TruthSource | None = None) -> list[Detection]:
        """Detections for one observation."""

    def stream(
        self, observations: Iterable[Observation], truth: TruthSource | None = None
    ) -> Iterator[list[Detection]]:
        """Detections for each observation of a camera stream, in order. One at a time here; a plugin
        whose work splits across cores overlaps consecutive frames (posenet)."""
        for observation in observations:
            yield self.perceive(observation, truth)


def available() -> dict[str, str]:
    """Plugin name -> 'module:Class', from the installed entry points."""
    return {ep.name: ep.value for ep in entry_points(group=GROUP)}


def load(name: str, **options: Any) -> Perception:
    plugins = available()
    if name not in plugins:
        raise PerceptionError(f"unknown perception plugin {name!r}; available: {', '.join(sorted(plugins)) or 'none'}")
    ep = next(ep for ep in entry_points(group=GROUP) if ep.name == name)
    try:
        cls = ep.load()
    except ImportError as exc:
        raise PerceptionError(f"perception plugin {name!r} failed to import: {exc}") from exc
    return cls(**options)
