"""`posenet`: the learned perception plugin. It sees what a real robot has and nothing else.

From the observation it uses the camera image, the intrinsics, the camera's calibrated world pose and
the inventory of declared objects; the camera-to-table transform comes from the ArUco marker in the
same image (it frames the table's region of interest and gives the support plane). It never asks the
simulator anything: `perceive` ignores the truth source it is offered.

After the network, the support prior uses the table: a part lying upright (a board flat, a button
on its stem) gets its depth from the camera ray through its detected centre meeting the plane at its
resting height, and its tilt removed; a button whose centre then falls on a detected board's slot is
snapped to that slot's seated pose. Boards are turned to the world-frame slot rule (slot 1 at the
smaller marker-frame x), since the camera cannot tell a board's ends apart. `unknown_button`
detections are resolved by elimination when exactly one look-alike of the inventory is still
unlocated, and otherwise reported as ambiguous (no name), never guessed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS
from domains.objects import BoardSpec
from perception.aruco import MarkerNotFoundError, detect
from perception.plugin import Detection, Observation, Perception, TruthSource

SHIPPED = Path(__file__).parent / "checkpoints" / "cell_lite.pt"
LOOK_ALIKES = ("red_button", "arrow_button")
UPRIGHT_TILT = np.radians(35.0)  # a detection tilted less than this is taken to stand on its support
SLOT_SNAP = 0.012  # m: a button centre this close to a slot's axis is taken to sit in it
MARKER_ID, MARKER_SIZE = 0, 0.06


def default_checkpoint() -> Path | None:
    """The checkpoint shipped with the package, when it is there."""
    return SHIPPED if SHIPPED.exists() else None


def _ray_to_plane(T_table_cam: np.ndarray, centre_cam: np.ndarray, height: float) -> np.ndarray:
    """Where the camera ray through `centre_cam` meets the table-frame plane z = height (table frame)."""
    o = T_table_cam[:3, 3]
    d = T_table_cam[:3, :3] @ (centre_cam / np.linalg.norm(centre_cam))
    if abs(d[2]) < 1e-6:
        return T_table_cam[:3, :3] @ centre_cam + o
    s = (height - o[2]) / d[2]
    return o + s * d


def support_prior(label: str, T_table_obj: np.ndarray, T_table_cam: np.ndarray) -> np.ndarray | None:
    """The upright resting pose this detection is (table frame), or None when it is not upright."""
    spec = BOARDS.get(label) or BUTTONS.get(label if label != "unknown_button" else "red_button")
    if spec is None:
        return None
    z = T_table_obj[:3, 2]
    if np.arccos(np.clip(z[2], -1, 1)) > UPRIGHT_TILT:
        return None
    resting = {r.name: r for r in spec.resting_poses}
    rest = resting.get("flat") or resting.get("upright")
    height = float(rest.pose[2, 3])
    centre_cam = np.linalg.solve(T_table_cam, T_table_obj)[:3, 3]
    xyz = _ray_to_plane(T_table_cam, centre_cam, height)
    x = T_table_obj[:3, 0]
    yaw = float(np.arctan2(x[1], x[0]))
    return P.make(xyz, P.rot_z(yaw))


def prior_poses(labels: list[str], scores: list[float], poses: list[np.ndarray], T_table_cam: np.ndarray):
    """The support prior over one image's detections (table frame): upright parts onto their support,
    then buttons standing on a detected board's slot onto that slot's seated pose."""
    out = []
    for label, T in zip(labels, poses, strict=True):
        snapped = support_prior(label, T, T_table_cam)
        out.append(T if snapped is None else snapped)
    boards = {}
    for label, _score, T in sorted(zip(labels, scores, out, strict=True), key=lambda x: -x[1]):
        if label in BOARDS and label not in boards:
            boards[label] = T
    for i, (label, T) in enumerate(zip(labels, out, strict=True)):
        spec = BUTTONS.get(label if label != "unknown_button" else "red_button")
        if spec is None or np.arccos(np.clip(T[2, 2], -1, 1)) > UPRIGHT_TILT:
            continue
        for bname, bpose in boards.items():
            slots = [
                sl
                for sl in BOARDS[bname].slot_poses(bpose).values()
                if np.linalg.norm((sl[:3, 3] - T[:3, 3])[:2]) < SLOT_SNAP
            ]
            if slots:
                seated = spec.seated_pose(slots[0])
                yaw = float(np.arctan2(T[1, 0], T[0, 0]))
                out[i] = P.make(seated[:3, 3], P.rot_z(yaw))
                break
    return out


def slot_rule(board_world: np.ndarray) -> np.ndarray:
    """A detected board's pose snapped to the world-frame slot rule (see BoardSpec.canonical)."""
    return BoardSpec.canonical(board_world)


def name_detections(located, inventory) -> list[Detection]:
    """(label, score, pose) -> Detections named from the inventory: the best of each object, look-alikes
    that show no face named by elimination when exactly one is unaccounted for, else left unnamed."""
    inventory = set(inventory)
    best: dict[str, tuple[float, np.ndarray]] = {}
    unknown = []
    for label, score, pose in sorted(located, key=lambda x: -x[1]):
        if label == "unknown_button":
            unknown.append((score, pose))
        elif label in inventory and label not in best:
            best[label] = (score, slot_rule(pose) if label in BOARDS else pose)
    out = [Detection(n, pose, s, n) for n, (s, pose) in best.items()]
    missing = [n for n in LOOK_ALIKES if n in inventory and n not in best]
    for i, (score, pose) in enumerate(unknown):
        if i == 0 and len(missing) == 1:  # elimination: the one look-alike not seen is this one
            out.append(Detection(missing[0], pose, score, missing[0]))
        else:
            out.append(Detection("unknown_button", pose, score, None))
    return out


class PosenetPerception(Perception):
    name = "posenet"
    description = "EfficientPose-style network on the camera image (never reads simulator poses)"
    uses_simulator_truth = False

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        score_threshold: float | None = None,
        prior: bool = True,
        marker_id: int = MARKER_ID,
        marker_size: float = MARKER_SIZE,
    ):
        from perception.posenet.predict import Predictor

        path = Path(checkpoint) if checkpoint else default_checkpoint()
        if path is None:
            raise FileNotFoundError("posenet has no checkpoint: pass --checkpoint PATH (from `teachcell train`)")
        self.predictor = Predictor(path)
        self.checkpoint = path
        self.score_threshold, self.prior = score_threshold, prior
        self.marker_id, self.marker_size = marker_id, marker_size
        self.last: dict = {}

    def perceive(self, observation: Observation, truth: TruthSource | None = None) -> list[Detection]:
        if observation.image is None or observation.intrinsics is None or observation.camera_pose is None:
            raise ValueError("posenet needs the camera image, its intrinsics and the camera's calibrated pose")
        k = observation.intrinsics
        K = k.K
        try:
            marker = detect(observation.image, K, k.distortion, self.marker_id, self.marker_size)
            T_cam_table = marker.camera_to_marker
        except MarkerNotFoundError as exc:
            raise ValueError(f"posenet cannot frame the table: {exc}") from exc
        raw, timing = self.predictor.predict(observation.image, K, T_cam_table, self.score_threshold)
        T_table_cam = np.linalg.inv(T_cam_table)
        world_of_table = observation.camera_pose @ T_cam_table
        in_table = [T_table_cam @ d.T for d in raw]
        if self.prior:
            in_table = prior_poses([d.label for d in raw], [d.score for d in raw], in_table, T_table_cam)
        located = [(d.label, d.score, world_of_table @ T) for d, T in zip(raw, in_table, strict=True)]
        dets = self._name(located, observation.inventory)
        self.last = {"raw": raw, "timing": timing, "marker_camera": T_cam_table}
        return dets

    def _name(self, located, inventory) -> list[Detection]:
        return name_detections(located, inventory)
