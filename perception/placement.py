"""Physically plausible placement of objects on the table surface found from the marker.

The thesis's three transforms: the surface (from the marker), a random in-plane placement
(x, y, yaw), and the object's resting correction:

    t = t_s + R_s t_r + R_s R_r t_c        R = R_s R_r R_c

Objects that would overlap (their footprints on the surface, from their meshes) are resampled a
bounded number of times; buttons may instead be seated in a free slot of a placed board through the
catalogue's seated transform. Attempts and failures are counted for the dataset's log.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import numpy as np
from shapely.geometry import MultiPoint, Point

from domains import catalogues
from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS

MARKER_CLEARANCE = 0.05  # m from the marker's centre kept free, so the marker stays readable


def compose(surface: np.ndarray, x: float, y: float, yaw: float, correction: np.ndarray) -> np.ndarray:
    """T = T_s T_r T_c, written out as the thesis's t and R."""
    R_s, t_s = surface[:3, :3], surface[:3, 3]
    R_r, t_r = P.rot_z(yaw), np.array([x, y, 0.0])
    R_c, t_c = correction[:3, :3], correction[:3, 3]
    return P.make(t_s + R_s @ t_r + R_s @ R_r @ t_c, R_s @ R_r @ R_c)


@cache
def hull_vertices(name: str) -> np.ndarray:
    return np.asarray(catalogues.mesh(name).convex_hull.vertices)


def footprint(name: str, pose_on_surface: np.ndarray):
    """The object's shadow on the surface plane (shapely polygon), from its mesh."""
    v = hull_vertices(name) @ pose_on_surface[:3, :3].T + pose_on_surface[:3, 3]
    return MultiPoint(v[:, :2]).convex_hull


def lowest_point(name: str, pose_on_surface: np.ndarray) -> float:
    v = hull_vertices(name) @ pose_on_surface[:3, :3].T + pose_on_surface[:3, 3]
    return float(v[:, 2].min())


@dataclass
class PlacementConfig:
    x: tuple[float, float] = (-0.16, 0.16)  # m, in the marker frame
    y: tuple[float, float] = (-0.16, 0.16)
    yaw: tuple[float, float] = (-np.pi, np.pi)
    slot_probability: float = 0.4
    max_attempts: int = 50


@dataclass
class Placed:
    name: str
    label: str  # class to write (may become unknown_button later), or "" for an unlabelled decoy
    on_surface: np.ndarray = field(repr=False)  # pose in the surface (marker) frame
    resting: str = ""
    slot: str | None = None


@dataclass
class PlacementLog:
    attempts: int = 0
    resamples: int = 0
    failures: int = 0  # objects left out after max_attempts


def place_objects(
    names: list[str], rng: np.random.Generator, config: PlacementConfig, log: PlacementLog, decoys: tuple[str, ...] = ()
) -> list[Placed]:
    """Boards first (so buttons can be seated), then buttons, then decoys; all in the surface frame."""
    placed: list[Placed] = []
    shapes = [Point(0, 0).buffer(MARKER_CLEARANCE)]
    free_slots: list[tuple[str, np.ndarray]] = []
    order = sorted(names, key=lambda n: n not in BOARDS) + list(decoys)
    for name in order:
        spec = catalogues.spec(name)
        label = "" if name in decoys and name not in names else name
        if name in BUTTONS and free_slots and rng.random() < config.slot_probability:
            slot, slot_pose = free_slots.pop(int(rng.integers(len(free_slots))))
            placed.append(Placed(name, label, spec.seated_pose(slot_pose), "seated", slot))
            continue
        rests = spec.resting_poses
        weights = np.array([r.probability for r in rests])
        for _ in range(config.max_attempts):
            log.attempts += 1
            rest = rests[int(rng.choice(len(rests), p=weights / weights.sum()))]
            x, y = rng.uniform(*config.x), rng.uniform(*config.y)
            pose = compose(np.eye(4), x, y, rng.uniform(*config.yaw), rest.pose)
            shape = footprint(name, pose)
            if not any(shape.intersects(s) for s in shapes):
                shapes.append(shape)
                placed.append(Placed(name, label, pose, rest.name))
                if name in BOARDS:
                    free_slots += list(BOARDS[name].slot_poses(pose).items())
                break
            log.resamples += 1
        else:
            log.failures += 1
    return placed
