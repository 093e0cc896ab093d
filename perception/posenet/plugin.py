"""`posenet`: the learned perception plugin. It sees what a real robot has and nothing else.

From the observation it uses the camera image, the intrinsics, the camera's calibrated world pose and
the inventory of declared objects; the camera-to-table transform comes from the ArUco marker in the
same image (it frames the table's region of interest and gives the support plane). It never asks the
simulator anything: `perceive` ignores the truth source it is offered.

After the network, `perception.posenet.resting` puts each detection on the table (the support prior and
the acting path's rules) and reads the look-alikes' faces. `unknown_button` detections are resolved by
elimination when exactly one look-alike of the inventory is still unlocated, and otherwise reported as
ambiguous (no name), never guessed.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numba
import numpy as np

from domains.buttons.catalogue import BOARDS, LOOK_ALIKES, UNKNOWN_BUTTON
from perception import lens
from perception.aruco import MarkerNotFoundError, detect, detect_table, find_markers
from perception.plugin import Detection, Observation, Perception, TruthSource
from perception.posenet.data import region_box
from perception.posenet.resting import RECALL_FLOOR, ray_to_plane, read_faces, slot_rule, table_poses
from perception.refine import EdgeAligner, edge_fields

# cell_lite.pt (the cell set alone, sessions 7-10) stays beside it for the rows measured with it
SHIPPED = Path(__file__).parent / "checkpoints" / "cell_near_lite.pt"
LOOK_ALIKE_TWIN_IOU = 0.3  # a weak look-alike reading over a strong one's box by more is its duplicate
MARKER_ID, MARKER_SIZE = 0, 0.06


@dataclass(frozen=True)
class SeenTable:
    """The table as the marker last framed it: kept for a fixed camera, whose table holds while a part
    or the arm hides the marker, and whose markers are looked for where they were first."""

    T_cam_table: np.ndarray
    camera_pose: np.ndarray  # the calibrated camera pose it was seen from
    corners: dict  # marker id -> its image corners then
    marker_pose: np.ndarray | None = None  # the table marker's calibrated pose then (another cell, another table)

    def holds_for(self, observation: Observation) -> bool:
        """Whether this table still holds for `observation`: the camera and the marker where they were."""
        if not np.allclose(self.camera_pose, observation.camera_pose):
            return False
        if self.marker_pose is None or observation.marker_pose is None:
            return self.marker_pose is None and observation.marker_pose is None
        return bool(np.allclose(self.marker_pose, observation.marker_pose))


@dataclass(frozen=True)
class _Look:
    """One frame as far as the network takes it (`PosenetPerception._look`): the pinhole image and
    intrinsics, the table's frame, the edge field being drawn, and the detections in the camera frame."""

    image: np.ndarray
    intrinsics: object
    T_cam_table: np.ndarray
    field: Future | None
    marker_seen: bool
    seen_markers: list
    found: list
    timing: dict
    acting: float
    started: float  # time.perf_counter() when the frame's look began


def default_checkpoint() -> Path | None:
    """The checkpoint shipped with the package, when it is there."""
    return SHIPPED if SHIPPED.exists() else None


def on_seen_marker(centre_cam: np.ndarray, T_table_cam: np.ndarray, markers) -> bool:
    """Whether the camera ray through a detection's centre meets the table on the black square of a
    marker seen whole in this image. No part can lie there (it would hide the marker), so such a
    detection is the marker itself taken for a part: a board and a marker are both flat dark-edged
    rectangles. `markers`: (id, black side, pose in the table frame) of the markers seen."""
    on_table = np.r_[ray_to_plane(T_table_cam, centre_cam, 0.0), 1.0]
    for _, size, T_table_marker in markers:
        local = np.linalg.solve(T_table_marker, on_table)
        if abs(local[0]) < size / 2 and abs(local[1]) < size / 2:
            return True
    return False


def recall_inventory(detections: list, acting: float, inventory, held: str | None = None) -> list:
    """The detections at or above the acting score, plus, for each inventory object with none there, its
    best detection down to RECALL_FLOOR. The inventory says the object is in the cell, so a weak reading
    of it is better than none (a button seated in a board, seen from above, scores lower than one on
    the table); one that is wrong makes the action's effects fail to show, which the tree catches.

    Boards are one grey block in two lengths, and the network takes one for the other: a board seen
    strongly a second time while the inventory's other board is not seen strongly is that other board
    (bench/solve insert_one seed 72: board2 read as a second board3 at 0.67, while the best board2
    reading, 0.21, lay on the safety button 160 mm away). The edge alignment then fits it with its own
    outline. A look-alike seen under the other's name is recalled too (`_look_alike_recall`), but not
    while a part is `held` (the name believed in the gripper), whose own readings may be that one."""
    strong = sorted((d for d in detections if d.score >= acting), key=lambda d: -d.score)
    unseen_boards = [b for b in BOARDS if b in inventory and all(d.label != b for d in strong)]
    kept: set[str] = set()
    for i, d in enumerate(strong):
        if d.label in BOARDS and d.label in kept and unseen_boards:
            strong[i] = replace(d, label=unseen_boards.pop(0))
        kept.add(strong[i].label)
    seen = {d.label for d in strong}
    weak = {}
    for d in sorted(detections, key=lambda d: -d.score):
        if d.score < acting and d.label in inventory and d.label not in seen:
            weak.setdefault(d.label, d)
    recalled = strong + list(weak.values())
    return recalled if held else recalled + _look_alike_recall(detections, acting, inventory, strong, weak)


def _look_alike_recall(detections: list, acting: float, inventory, strong: list, weak: dict) -> list:
    """For each look-alike of the inventory with no reading of its own, the best weak
    reading of the look-alike body under another look-alike's name, where that name is taken already
    at the acting score, as `unknown_button`, for its face or elimination to name. The red and arrow
    buttons are one body, and a reading of a name the cell holds once, seen elsewhere strongly, is the
    other button or a duplicate: an arrow seated beside the safety button's wide head read as a second
    red at 0.24, the real red at 0.95 across the table, and its slot read empty after a true insertion
    (bench/solve three seed 67). A duplicate overlaps its strong twin, and is left (box IoU above
    LOOK_ALIKE_TWIN_IOU with any strong look-alike reading)."""
    from perception.metrics import iou

    body = (*LOOK_ALIKES, UNKNOWN_BUTTON)
    taken = {d.label for d in strong}
    missing = [n for n in LOOK_ALIKES if n in inventory and n not in taken and n not in weak]
    # a strong unnamed reading already stands for one of them (the naming's elimination)
    wanted = len(missing) - sum(d.label == UNKNOWN_BUTTON for d in strong)
    twins = np.array([d.box for d in strong if d.label in body], float).reshape(-1, 4)
    out = []
    for d in sorted(detections, key=lambda d: -d.score):
        if len(out) >= wanted:
            break
        if d.score >= acting or d.label not in body or (d.label != UNKNOWN_BUTTON and d.label not in taken):
            continue
        if len(twins) and iou(np.asarray(d.box, float)[None], twins).max() > LOOK_ALIKE_TWIN_IOU:
            continue
        out.append(replace(d, label=UNKNOWN_BUTTON))
    return out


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
        refine: bool = True,
        marker_id: int = MARKER_ID,
        marker_size: float = MARKER_SIZE,
        engine: str = "auto",
    ):
        """`engine`: how the network runs (`perception.posenet.engine`: auto, onnxruntime, torch)."""
        from perception.posenet.predict import Predictor

        path = Path(checkpoint) if checkpoint else default_checkpoint()
        if path is None:
            raise FileNotFoundError("posenet has no checkpoint: pass --checkpoint PATH (from `teachcell train`)")
        self.predictor = Predictor(path, engine)
        self.checkpoint = path
        self.score_threshold, self.prior, self.refine = score_threshold, prior, refine
        self.marker_id, self.marker_size = marker_id, marker_size
        self.last: dict = {}

    def perceive(self, observation: Observation, truth: TruthSource | None = None) -> list[Detection]:
        return self._read(self._look(observation), observation)

    def stream(
        self, observations: Iterable[Observation], truth: TruthSource | None = None
    ) -> Iterator[list[Detection]]:
        """`perceive` over a camera stream, with the next frame's network running while this frame's
        detections are put on the table: the network and the marker (ONNX Runtime and OpenCV let go
        of the interpreter) on one core, the table rules (Python) on the other. The same detections,
        frame for frame, as `perceive` one at a time; more frames a second, each a little later (the
        two frames share the cores). Frames are looked at in order, so the marker remembered from one
        frame frames the next."""
        frames = iter(observations)
        current = next(frames, None)
        if current is None:
            return
        ahead = self._lookahead().submit(self._look, current)
        for following in frames:
            look = ahead.result()
            ahead = self._lookahead().submit(self._look, following)
            yield self._read_beside(look, current)
            current = following
        yield self._read_beside(ahead.result(), current)

    def _read_beside(self, look: _Look, observation: Observation) -> list[Detection]:
        """`_read` on one core while the next frame's look has the other: the edge search's compiled
        kernel, which spreads over every core when it has them to itself, kept to this one (alone on
        two cores, 16.7 frames/s and 106 ms a frame this way, 15.7 and 126 ms spread over both)."""
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return self._read(look, observation)
        finally:
            numba.set_num_threads(threads)

    def _look(self, observation: Observation) -> _Look:
        """The frame's network detections in the camera frame, framed by its marker: what needs only
        the image, its calibration and the marker remembered from the frames before."""
        started = time.perf_counter()
        if observation.image is None or observation.intrinsics is None or observation.camera_pose is None:
            raise ValueError("posenet needs the camera image, its intrinsics and the camera's calibrated pose")
        k, image = observation.intrinsics, observation.image
        if lens.distorts(k):  # the network, the marker and the edges all work on the pinhole image
            image, k = lens.undistort(image, k), lens.pinhole(k)
        K = k.K
        # the edge field needs only the image: it is drawn on the second core while the marker and the
        # network run on the first (OpenCV and ONNX Runtime both let go of the interpreter)
        field = self._pool().submit(edge_fields, image) if self.prior and self.refine else None
        layout = [(self.marker_id, self.marker_size, np.eye(4))]
        every = len(observation.markers) > 1 and observation.marker_pose is not None
        if every:  # every declared marker in one solve: the table frame is the first marker's
            to_table = np.linalg.inv(observation.marker_pose)
            layout = [(i, size, to_table @ pose) for i, size, pose in observation.markers]
        last: SeenTable | None = getattr(self, "_table", None)
        still = last is not None and last.holds_for(observation)
        try:
            # the camera has not moved: look for the markers where they were last frame, when that frame
            # saw them all (else the whole image: a marker once hidden would never be looked for again)
            whole = still and {m[0] for m in layout} <= set(last.corners)
            markers = find_markers(image, last.corners if whole else None)
            if every:
                marker = detect_table(image, K, k.distortion, layout, markers)
            else:
                marker = detect(image, K, k.distortion, self.marker_id, self.marker_size, markers)
            if still and not set(last.corners) <= set(marker.ids):
                # fewer markers than the table was last framed by: the arm or a part hides some. The camera
                # has not moved, so that table holds, and it is better pinned (one marker: 4.7 mm off at the
                # workspace, four: 0.13). Solved from those left, and kept, it was every later frame's
                # table: bench/solve.py's workers carried a marker the arm had hidden into the next
                # episodes, and beside the look-alikes the 4.7 mm put the safety button on the puck.
                T_cam_table = last.T_cam_table
            else:
                T_cam_table = marker.camera_to_marker
                corners = {i: markers[i] for i in marker.ids}
                calibrated = None if observation.marker_pose is None else observation.marker_pose.copy()
                self._table = SeenTable(T_cam_table, observation.camera_pose.copy(), corners, calibrated)
            marker_seen, seen_markers = True, [m for m in layout if m[0] in marker.ids]
        except MarkerNotFoundError as exc:
            # A part or the arm may hide the marker for a moment; the camera has not moved since it was
            # last seen (same calibrated pose), so that table still holds. Never seen: no table at all.
            if not still:
                raise ValueError(f"posenet cannot frame the table: {exc}") from exc
            T_cam_table, marker_seen, seen_markers = last.T_cam_table, False, []
        acting = self.predictor.preset.score_threshold if self.score_threshold is None else self.score_threshold
        region = region_box(*observation.workspace) if observation.workspace else None
        found, timing = self.predictor.predict(image, K, T_cam_table, min(acting, RECALL_FLOOR), region)
        return _Look(image, k, T_cam_table, field, marker_seen, seen_markers, found, timing, acting, started)

    def _read(self, look: _Look, observation: Observation) -> list[Detection]:
        """A frame's network detections put on the table, read and named: the acting path."""
        image, k, K, T_cam_table, field = look.image, look.intrinsics, look.intrinsics.K, look.T_cam_table, look.field
        found, acting, seen_markers = look.found, look.acting, look.seen_markers
        # before the prior, which seats buttons on the boards it is given and aligns one board per name
        T_table_cam = np.linalg.inv(T_cam_table)
        on_marker = [on_seen_marker(d.t, T_table_cam, seen_markers) for d in found]
        plausible = [d for d, clash in zip(found, on_marker, strict=True) if not clash]
        raw = recall_inventory(plausible, acting, observation.inventory, observation.believed_held)
        if observation.marker_pose is not None:
            world_of_table = observation.marker_pose
        else:
            world_of_table = observation.camera_pose @ T_cam_table
        if self.prior:
            held = observation.believed_held
            skip = tuple(i for i, d in enumerate(raw) if held and d.label in (held, "unknown_button"))
            aligner = EdgeAligner(image, K, T_cam_table, field.result()) if field is not None else None
            labels, in_table = table_poses(self.predictor, raw, T_cam_table, skip, aligner, observation.inventory)
        else:
            labels, in_table = [d.label for d in raw], [np.linalg.solve(T_cam_table, d.T) for d in raw]
        if self.prior:
            labels, in_table = read_faces(labels, in_table, T_cam_table, skip, image, K, [d.score for d in raw])
        located = [
            (lb, d.score, world_of_table @ T) for lb, d, T in zip(labels, raw, in_table, strict=True) if lb is not None
        ]
        dets = self._name(located, observation.inventory)
        self.last = {
            "raw": raw,
            "timing": look.timing,
            "marker_camera": T_cam_table,
            "marker_seen": look.marker_seen,
            "marker_ids": [m[0] for m in seen_markers],  # the markers this frame found
            "on_marker": [d.label for d, clash in zip(found, on_marker, strict=True) if clash and d.score >= acting],
            "recalled": [d.label for d in raw if d.score < acting],
            "image": image,  # what the network saw (undistorted), with its pinhole intrinsics
            "intrinsics": k,
            # from the frame's arrival to its detections: in a stream, its look began while the frame
            # before was still being read
            "latency_s": time.perf_counter() - look.started,
        }
        return dets

    def _name(self, located, inventory) -> list[Detection]:
        return name_detections(located, inventory)

    def _lookahead(self) -> ThreadPoolExecutor:
        if getattr(self, "_looker", None) is None:
            self._looker = ThreadPoolExecutor(1, thread_name_prefix="posenet-look")
        return self._looker

    def _pool(self) -> ThreadPoolExecutor:
        if getattr(self, "_workers", None) is None:
            self._workers = ThreadPoolExecutor(1, thread_name_prefix="posenet-edges")
        return self._workers
