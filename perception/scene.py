"""The scene manager: detections -> symbolic state, shared by every perception plugin.

A button is in a slot when its distance to the slot's seated pose is under a threshold and the
double-check holds: the button's nearest slot is that slot and the slot's nearest button is that
button. Distances are centre-to-centre (CC: button centre to seated centre), the symmetric average
distance (AD-S: mean distance from the model points at the seated pose to the nearest model point at
the detected pose, computed with a KD-tree), or `seated` (the execution test: within 3 mm of the seat along
the slot axis and 5 degrees of it, so a button jammed on the rim or tipped in the hole is not "in").
Gripper atoms come from the robot's own signals: what the executor believes it picked, confirmed by
the finger width.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numba
import numpy as np
from scipy.spatial import cKDTree

from domains.atoms import Atom
from domains.buttons.catalogue import BOARDS, BUTTONS, GRIPPER
from domains.meshes import model_points
from domains.objects import seat_error
from perception.plugin import Detection

METRICS = ("seated", "cc", "ads")
# m. `seated` is the execution test (within 3 mm of the seated pose and 5 degrees of the slot axis); the
# thesis's swept CC / AD-S thresholds are for the semantics study, where 50 mm is typical.
DEFAULT_THRESHOLD = {"seated": 0.003, "cc": 0.010, "ads": 0.010}
SEATED_TILT = np.radians(5.0)
SEATED_LATERAL = 0.008  # m: well inside this slot's 11.5 mm hole radius, far from the next slot (50 mm)
MIN_HELD_WIDTH = 0.004  # m: below this the pads have closed on nothing
MODEL_POINTS = 2000  # surface samples for AD-S: at 500 the sampling alone reads 1.4 mm for a perfect pose
UPRIGHT_TILT = np.radians(30)
TABLE_HEIGHT_TOLERANCE = 0.004  # m; a seated button stands 6 mm higher than one on the table


@cache
def _points(name: str) -> np.ndarray:
    return model_points(BUTTONS[name], MODEL_POINTS, seed=0)


@cache
def _tree(name: str) -> cKDTree:
    return cKDTree(_points(name))


# Query points of the lookup AD-S. The table is exact in the revolved model, so the sampling left is
# only in the mean: with 1000 of the 2000 points the result stays within 1 mm of the 2000-point KD-tree
# AD-S over random poses up to 2 cm and 15 degrees apart (tests/test_scene_manager.py).
QUERY_POINTS = 1000
FIELD_STEP = 0.00025  # m: grid of the revolved distance field (bilinear error well under 0.1 mm)
FIELD_PAD = 0.1  # m around the body; beyond it distances only need to be "far"


@cache
def _field(name: str) -> tuple[np.ndarray, float, float]:
    """Distance to the nearest model point, tabulated over the (r, z) half-plane of the button's axis.

    Every button is a body of revolution (the arrow's design is printed, not shaped), so the nearest
    model point to any point lies in that point's own half-plane through the axis: the 3D search
    becomes a lookup. The table is made once from the model points swung into the half-plane (the
    model densified by its own symmetry), with a 2D KD-tree."""
    pts = _points(name)
    profile = np.column_stack([np.hypot(pts[:, 0], pts[:, 1]), pts[:, 2]])
    z0 = profile[:, 1].min() - FIELD_PAD
    r = np.arange(0.0, profile[:, 0].max() + FIELD_PAD, FIELD_STEP)
    z = np.arange(z0, profile[:, 1].max() + FIELD_PAD, FIELD_STEP)
    R, Z = np.meshgrid(r, z, indexing="ij")
    d, _ = cKDTree(profile).query(np.column_stack([R.ravel(), Z.ravel()]))
    return d.reshape(R.shape), z0, FIELD_STEP


@numba.njit(cache=True)
def _lookup(field: np.ndarray, z0: float, step: float, x: float, y: float, z: float) -> float:
    """Bilinear read of the revolved table at a point in the button's frame, plus the way out to it
    for a point beyond the table (so far poses stay far, however coarse the border)."""
    i = np.hypot(x, y) / step
    j = (z - z0) / step
    hi_i, hi_j = field.shape[0] - 1, field.shape[1] - 1
    ci, cj = min(max(i, 0.0), hi_i), min(max(j, 0.0), hi_j)
    i0, j0 = min(int(ci), hi_i - 1), min(int(cj), hi_j - 1)
    fi, fj = ci - i0, cj - j0
    d = (field[i0, j0] * (1 - fj) + field[i0, j0 + 1] * fj) * (1 - fi)
    d += (field[i0 + 1, j0] * (1 - fj) + field[i0 + 1, j0 + 1] * fj) * fi
    return d + np.hypot(i - ci, j - cj) * step


@numba.njit(cache=True)
def _mean_lookup(field: np.ndarray, z0: float, step: float, pts: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """Per relative pose (T, 4, 4): the mean table distance of the points moved by it, in one pass
    (no (T, N, 3) array is made: the semantics sweep calls this for every button of every image)."""
    out = np.empty(rel.shape[0])
    for t in range(rel.shape[0]):
        acc = 0.0
        for n in range(pts.shape[0]):
            p = pts[n]
            x = rel[t, 0, 0] * p[0] + rel[t, 0, 1] * p[1] + rel[t, 0, 2] * p[2] + rel[t, 0, 3]
            y = rel[t, 1, 0] * p[0] + rel[t, 1, 1] * p[1] + rel[t, 1, 2] * p[2] + rel[t, 1, 3]
            z = rel[t, 2, 0] * p[0] + rel[t, 2, 1] * p[1] + rel[t, 2, 2] * p[2] + rel[t, 2, 3]
            acc += _lookup(field, z0, step, x, y, z)
        out[t] = acc / pts.shape[0]
    return out


def ads_distance(button: str, pose: np.ndarray, target: np.ndarray) -> float:
    """Symmetric average distance between the button's model at `pose` and at `target` (m)."""
    return float(ads_distances(button, pose, target[None])[0])


def ads_distances(button: str, pose: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """AD-S from the model at `pose` to the model at each of (T, 4, 4) `targets`, in one compiled pass."""
    rel = np.linalg.solve(pose[None], targets)  # each target in the detected pose's frame
    field, z0, step = _field(button)
    return _mean_lookup(field, z0, step, _query_points(button), np.ascontiguousarray(rel, dtype=float))


@cache
def _query_points(name: str) -> np.ndarray:
    return np.ascontiguousarray(_points(name)[:QUERY_POINTS], dtype=float)


def prepare_ads(buttons=tuple(BUTTONS)) -> None:
    """Build the tables and compile the lookup now, so a timed sweep measures distances, not set-up."""
    for b in buttons:
        ads_distances(b, np.eye(4), np.eye(4)[None])


def ads_distance_kdtree(button: str, pose: np.ndarray, target: np.ndarray) -> float:
    """The same with a 3D KD-tree over the sampled points: the reference the lookup is tested against."""
    rel = np.linalg.solve(pose, target)
    pts = _points(button) @ rel[:3, :3].T + rel[:3, 3]
    d, _ = _tree(button).query(pts)
    return float(d.mean())


def cc_distance(pose: np.ndarray, target: np.ndarray) -> float:
    return float(np.linalg.norm(pose[:3, 3] - target[:3, 3]))


@dataclass(frozen=True)
class SlotAssignment:
    button: str
    slot: str
    distance: float


class SceneManager:
    def __init__(self, inventory: list[str] | tuple[str, ...], metric: str = "seated", threshold: float | None = None):
        if metric not in METRICS:
            raise ValueError(f"unknown slot metric {metric!r}; valid: {', '.join(METRICS)}")
        self.inventory = tuple(inventory)
        self.metric = metric
        self.threshold = DEFAULT_THRESHOLD[metric] if threshold is None else threshold

    def distances(self, detections: list[Detection]) -> dict[tuple[str, str], float]:
        """Distance of every detected (named) button to every slot of every detected board."""
        poses = {d.name: d.pose for d in detections if d.name}
        out = {}
        for board in (b for b in BOARDS if b in poses):
            for slot, slot_pose in BOARDS[board].slot_poses(poses[board]).items():
                for button in (b for b in BUTTONS if b in poses):
                    seated = BUTTONS[button].seated_pose(slot_pose)
                    if self.metric == "cc":
                        out[(button, slot)] = cc_distance(poses[button], seated)
                    elif self.metric == "ads":
                        out[(button, slot)] = ads_distance(button, poses[button], seated)
                    else:
                        # REFERENCE's seated test: along the slot axis and tilt; sideways the hole itself
                        # holds a seated button, so lateral only has to say "this hole, not the next"
                        err = seat_error(BUTTONS[button], poses[button], slot_pose)
                        inside = err.tilt <= SEATED_TILT and err.lateral < SEATED_LATERAL
                        out[(button, slot)] = abs(err.axial) if inside else np.inf
        return out

    def assignments(self, detections: list[Detection], exclude: tuple[str, ...] = ()) -> list[SlotAssignment]:
        """Button-slot pairs under the threshold that pick each other as nearest (the double-check)."""
        dist = {k: v for k, v in self.distances(detections).items() if k[0] not in exclude}
        out = []
        for (button, slot), d in dist.items():
            if d >= self.threshold:
                continue
            nearest_slot = min((v, s) for (b, s), v in dist.items() if b == button)[1]
            nearest_button = min((v, b) for (b, s), v in dist.items() if s == slot)[1]
            if nearest_slot == slot and nearest_button == button:
                out.append(SlotAssignment(button, slot, d))
        return sorted(out, key=lambda a: a.slot)

    def state(
        self, detections: list[Detection], believed_held: str | None = None, finger_width: float = 0.0
    ) -> frozenset:
        """The symbolic state. Buttons neither held, slotted nor upright on the table get no location
        atom: a button on its side is not something the taught top-down skills can pick."""
        atoms: set[Atom] = set()
        held = believed_held if believed_held is not None and finger_width >= MIN_HELD_WIDTH else None
        if held is None:
            atoms.add(Atom("is_gripper_empty", (GRIPPER,)))
        else:
            atoms.add(Atom("is_grasped", (held, GRIPPER)))
        poses = {d.name: d.pose for d in detections if d.name}
        slotted = {a.button: a.slot for a in self.assignments(detections, exclude=(held,) if held else ())}
        for board in (b for b in self.inventory if b in BOARDS and b in poses):
            for slot in BOARDS[board].slot_names:
                if slot not in slotted.values():
                    atoms.add(Atom("is_slot_empty", (slot,)))
        for button in (b for b in self.inventory if b in BUTTONS and b in poses):
            if button == held:
                continue
            if button in slotted:
                atoms.add(Atom("is_button_in_slot", (button, slotted[button])))
            elif self._upright_on_table(button, poses[button]):
                atoms.add(Atom("is_on_table", (button,)))
        return frozenset(atoms)

    def unlocated(self, detections: list[Detection], believed_held: str | None = None) -> list[str]:
        """Detected buttons the state gives no place: neither held, slotted nor upright on the table
        (lying on their side, or resting on a board) - not pickable by top-down taught skills."""
        placed = {a.args[0] for a in self.state(detections, believed_held, 1.0) if a.predicate != "is_slot_empty"}
        return [d.name for d in detections if d.name in BUTTONS and d.name not in placed]

    @staticmethod
    def upright(pose: np.ndarray) -> bool:
        """Standing on its stem, not tilted over (within UPRIGHT_TILT of the table's normal), wherever it stands."""
        return bool(np.arccos(np.clip(pose[2, 2], -1, 1)) < UPRIGHT_TILT)

    @classmethod
    def _upright_on_table(cls, button: str, pose: np.ndarray) -> bool:
        """Standing on its stem on the table plane (z = 0): not tilted over, not raised on a board."""
        return cls.upright(pose) and bool(abs(pose[2, 3] - BUTTONS[button].height / 2) < TABLE_HEIGHT_TOLERANCE)
