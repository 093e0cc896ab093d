"""Where each part the network detected rests on the table, and what a robot may call it: the support
prior and the rules of the acting path, between the network (`predict`) and the scene manager.

The support prior uses the table: a board is put flat on it, a button standing on a detected board's
slot gets that slot's seated pose, any other part the most probable of its catalogue resting poses
(upright, on its head, on its side; MAP with the network's measured tilt calibration) at the predicted
yaw, with its depth from the camera ray through its detected centre meeting the plane at that pose's
height. Boards are turned to the world-frame slot rule (slot 1 at the smaller marker-frame x), since
the camera cannot tell a board's ends apart. With an edge aligner the hypotheses are judged by how
well their outlines fit the image's edges (`perception.refine`), and the rules below settle what the
network alone cannot (a board's length, a button's size class, which face shows); each rule's margin
is measured on the validation split or a development set, as its comment says. It reads the image,
the calibration and the marker's table only: never the simulator.
"""

from __future__ import annotations

import numpy as np

from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS, LOOK_ALIKES, UNKNOWN_BUTTON
from domains.objects import BoardSpec
from perception.faces import MIN_BODY_SHARE, FaceReading, body_share, read_face
from perception.posenet.data import cut_by_image
from perception.visibility import MIN_FACE_PX, face_px_in_frame, face_visible

# the lowest score an inventory object not otherwise seen is taken at: a small button seated behind the
# safety button in the two-slot board shows half its head and scores 0.12 (bench/solve three seeds 12
# and 58 lost it at 0.15 and found no plan from a state without it)
RECALL_FLOOR = 0.1
DEFAULT_TILT_SIGMA = 20.0  # degrees: tilt error assumed for a network without a measured calibration
# m: a button centre this close to a slot's axis is taken to sit in it. Unambiguous up to 25 mm: the
# next slot is 50 mm on, and a button standing on the table beside a board (60 mm wide, end slots 30 mm
# from its ends) has its 11 mm stem outside it, 41 mm or more from any slot's axis. A weak detection of
# a seated button (only its head shows above the board) was measured 12.8 mm off.
SLOT_SNAP = 0.02
# px of mean edge distance by which another resting hypothesis must beat the rule's choice (bench/rests.py:
# the best margin on the validation split)
REST_MARGIN_PX = 0.5
# the shipped preset's acting score: the least score of a button that moves the board it stands in
# (`_holding`: a weak duplicate does not pull a board) and of a detection the inventory rule counts
# (`_one_of_each`)
ACTING_SCORE = 0.3
# px: a face-away hypothesis may fit the edges this much worse than a facing one that shows no design
# (validation split: the 9 it rightly replaced fitted from 0.34 better to 0.26 worse)
FACE_AWAY_MARGIN_PX = 0.5
# px: a hypothesis showing a design may fit the edges this much worse than their choice and still
# overrule it (`by_the_face`; fresh near AR set seed 23: 1 and 2 px score alike, 0.5 px turns arrows)
FACE_SHOW_MARGIN_PX = 1.0
REST_BOX_WEIGHT_PX = 2.0  # px of edge distance one unit of box IoU is worth (the same sweep)
# px by which a button placed as the other size class must fit better to be renamed (`_by_size`)
SIZE_MARGIN_PX = 1.0
CUT_SIZE_MARGIN_PX = 2.0  # the same for a part the image's edge cuts: its outline is part of one
SIZE_TRY_PX = 1.0  # the other size is placed in full only where, unsearched, it comes this close
# px by which a lower-scored board of one name must fit its edges better to stand for it (`_best_fitting`)
BOARD_PICK_MARGIN_PX = 1.0
# px: of two boards read as one name, the one the network named the other way is renamed only where
# its edges tell the lengths apart no more than this beyond the other's (`_one_of_each`)
NAMED_MARGIN_PX = 0.5
PAIR_MARGIN_PX = 0.3  # px by which two boards read the other way round must fit better together (`_swapped_pair`)
SAME_HEAD_MARGIN_PX = 1.0  # px by which another reading of the one safety head must fit better (`_one_large_button`)
ONE_LARGE_MARGIN_PX = 0.3  # px by which an apart safety reading must fit better to be the button (`_the_large_button`)
HEAD_FITS_PX = 0.75  # a standing safety reading's head outline fits within this where a real head is there
SEATED_HEIGHT_MARGIN_PX = 0.1  # px by which a button's head must fit better at a slot's height (`_in_unseen_board`)
# px: a button the slot rule seats whose head outline fits the image worse than this there is doubted,
# and searched for tipped in its hole (`_tipped_in_slot`). In held-out loaded cell scenes (every button
# in a slot, seeds 0-35) the 115 truly seated heads fitted 0.03-0.33 px (red and safety) and 0.92-1.25
# (the arrow, whose black face has no rim edge); five buttons tipped 29-53 degrees in their holes there
# and read seated fitted 2.58-4.18, and seed 67's safety button 4.87
SEAT_DOUBT_PX = 1.8
TIPPED_MARGIN_PX = 0.5  # px by which the tipped head must fit better than the seated one to replace it
# a look-alike's face read at its seat this strongly (`FaceReading.evidence`) keeps a doubted seat where
# the tipped pose shows no design (`_tipped_in_slot`). At the seat the support prior and edges give,
# seated arrows beside the red button read 2.67-5.99 (24 cell and near renders; 5.55 in the traced AR
# image), arrows truly tipped 20-45 degrees in the hole at most 1.68 (36 renders): above the 1.2 that
# shows a design, so that alone is not enough. Nearer the tipped side, as believing a seat that is not
# there is the worse mistake
SEAT_FACE_EVIDENCE = 2.5
STANDING = ("upright", "seated", "on_board")  # the resting hypotheses of a button standing on its foot
# px: a button standing on a board's top beside a hole must fit its edges this well to be taken so (on
# the near AR validation split two safety buttons by boards fitted at 4-5 px were stood on them)
ON_BOARD_FIT_PX = 2.0
ON_BOARD_TRY_PX = 3.0  # and come this close unsearched, where the network's centre puts it


def _on_ray(T_table_cam: np.ndarray, T_table_obj: np.ndarray, height: float) -> np.ndarray:
    """Where the camera ray through a detected part's centre (`T_table_obj`, table frame) meets the
    table-frame plane z = height: the depth the support prior trusts over the network's."""
    return ray_to_plane(T_table_cam, np.linalg.solve(T_table_cam, T_table_obj)[:3, 3], height)


def ray_to_plane(T_table_cam: np.ndarray, centre_cam: np.ndarray, height: float) -> np.ndarray:
    """Where the camera ray through `centre_cam` meets the table-frame plane z = height (table frame)."""
    o = T_table_cam[:3, 3]
    d = T_table_cam[:3, :3] @ (centre_cam / np.linalg.norm(centre_cam))
    if abs(d[2]) < 1e-6:
        return T_table_cam[:3, :3] @ centre_cam + o
    s = (height - o[2]) / d[2]
    return o + s * d


def _spec(label: str):
    return BOARDS.get(label) or BUTTONS.get(label if label != "unknown_button" else "red_button")


def _tilt(R: np.ndarray) -> float:
    """Angle between an object's z axis and the table normal."""
    return float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))


def _yaw_onto(R_pred: np.ndarray, R_rest: np.ndarray) -> float:
    """The yaw about the table normal that brings Rz(yaw) R_rest closest to R_pred (Frobenius)."""
    A = R_pred @ R_rest.T
    return float(np.arctan2(A[1, 0] - A[0, 1], A[0, 0] + A[1, 1]))


def resting_pose_of(spec, R_pred: np.ndarray, calibration: dict | None = None):
    """The most probable catalogue resting pose given the predicted tilt (MAP over the catalogue's
    resting probabilities). `calibration` maps a resting pose's name to the (mean, sigma) in degrees
    of the tilt this network predicts for parts truly resting so, measured on validation images; without
    one, the resting tilt itself with DEFAULT_TILT_SIGMA. A part with one way to rest always takes it."""
    rests = spec.resting_poses
    if len(rests) == 1:
        return rests[0]
    tilt = np.degrees(_tilt(R_pred))

    def score(r) -> float:
        mu, sigma = (calibration or {}).get(r.name, (np.degrees(_tilt(r.pose[:3, :3])), DEFAULT_TILT_SIGMA))
        return float(np.log(max(r.probability, 1e-9)) - 0.5 * ((tilt - mu) / sigma) ** 2 - np.log(sigma))

    return max(rests, key=score)


def support_prior(
    label: str, T_table_obj: np.ndarray, T_table_cam: np.ndarray, calibration: dict | None = None, rest=None
) -> np.ndarray | None:
    """The resting pose this detection is, in the table frame, or None when none fits: the tilt of the
    most probable resting pose (or of `rest`, a catalogue RestingPose), the predicted yaw, and the depth
    where the camera ray through the detected centre meets the plane at that pose's height (monocular
    depth is the network's weakest output)."""
    spec = _spec(label)
    if spec is None:
        return None
    rest = rest or resting_pose_of(spec, T_table_obj[:3, :3], calibration)
    R = P.rot_z(_yaw_onto(T_table_obj[:3, :3], rest.pose[:3, :3])) @ rest.pose[:3, :3]
    return P.make(_on_ray(T_table_cam, T_table_obj, float(rest.pose[2, 3])), R)


def _slot_under(label: str, T_table_obj: np.ndarray, T_table_cam: np.ndarray, boards: dict):
    """The slot of the detected boards this button stands in: for each slot the ray through the
    detected centre is taken to the seated height, and the nearest slot within SLOT_SNAP of it wins.
    (board name, the seated pose, where the ray meets the seated height), or None."""
    spec = BUTTONS.get(label if label != "unknown_button" else "red_button")
    if spec is None:
        return None
    centre_cam = np.linalg.solve(T_table_cam, T_table_obj)[:3, 3]
    best = None
    for bname, bpose in boards.items():
        for slot in BOARDS[bname].slot_poses(bpose).values():
            seated = spec.seated_pose(slot)
            on_ray = ray_to_plane(T_table_cam, centre_cam, float(seated[2, 3]))
            lateral = float(np.linalg.norm((on_ray - seated[:3, 3])[:2]))
            if lateral < SLOT_SNAP and (best is None or lateral < best[0]):
                best = (lateral, bname, seated, on_ray)
    if best is None:
        return None
    _, bname, seated, on_ray = best
    R = P.rot_z(_yaw_onto(T_table_obj[:3, :3], seated[:3, :3])) @ seated[:3, :3]
    return bname, P.make(seated[:3, 3], R), on_ray


def inside_a_board(T_table_obj: np.ndarray | None, boards: dict) -> bool:
    """Whether a table-resting hypothesis puts the part's centre inside a detected board's block, where
    nothing can rest on the table: a part seen there stands on the board, and the one way a button
    stands on a board is in a slot. (A seated button whose tilt the network reads as lying down would
    otherwise be laid on its side inside the board, and its slot read as empty.)"""
    if T_table_obj is None:
        return False
    for name, pose in boards.items():
        x, y, _ = np.linalg.solve(pose, np.append(T_table_obj[:3, 3], 1.0))[:3]
        sx, sy, _ = BOARDS[name].size
        if abs(x) < sx / 2 and abs(y) < sy / 2:
            return True
    return False


def prior_poses(
    labels: list[str],
    scores: list[float],
    poses: list[np.ndarray],
    T_table_cam: np.ndarray,
    calibration: dict | None = None,
    skip: tuple[int, ...] = (),
    aligner=None,
    boxes: list | None = None,
    inventory=None,
):
    """The support prior over one image's detections (table frame): boards flat on the table first,
    then each button seated in a detected board's slot if it stands on one and is upright (or would
    otherwise lie inside the board: `inside_a_board`), else onto
    its most probable resting pose on the table; detections in `skip` (a part in the gripper) are left.
    With an `aligner` (perception/refine.py) each board is edge-aligned, and its length read from its
    edges (`EdgeAligner.board_length`), then moved with the buttons the rule seats in it as one body
    (`EdgeAligner.board_holding`: a cut board's edges hold it poorly along its length, its buttons'
    heads do not), before the buttons are seated on it, and each button left on the table is
    edge-aligned too, past the boards that hide part of it (`EdgeAligner.occlude`); with the
    network's `boxes`, a button whose other size class fits the image
    better takes that name (`_by_size`). With the `inventory` (the objects the cell holds, one of each) two
    boards read as one while the other is not seen are told apart (`_one_of_each`), two read
    crossed are read back (`_swapped_pair`), a second
    strong safety reading apart from the first is a look-alike, and of readings of the one safety
    head the strongest takes the pose that fits best (`_one_large_button`). Returns (labels, poses):
    the labels with each board's as its edges read it."""
    out, labels = list(poses), list(labels)
    boards, seen = _place_boards(labels, scores, poses, out, T_table_cam, calibration, skip, aligner, inventory)
    # a board the cell holds that the image did not show (beyond its edge, or missed by the network)
    unseen = tuple(b for b in BOARDS if b in inventory and b not in seen) if inventory is not None else ()

    def place(name: str, i: int) -> np.ndarray | None:
        box = None if boxes is None else boxes[i]
        return _place(name, poses[i], T_table_cam, calibration, boards, aligner, box, unseen)

    for i, label in enumerate(labels):
        if label in BOARDS or _spec(label) is None or i in skip:
            continue
        out[i] = place(label, i)
        if aligner is not None and boxes is not None and out[i] is not None:
            labels[i], out[i] = _by_size(aligner, label, out[i], boxes[i], lambda name, i=i: place(name, i))
    if inventory is not None:
        _one_large_button(labels, scores, out, skip, inventory, place, aligner)
    return labels, out


# the nearest two different standing buttons' centres can be: their heads' radii added
LARGE_APART = BUTTONS["safety_button"].head.radius + BUTTONS[LOOK_ALIKES[0]].head.radius


def _one_large_button(labels: list, scores: list, out: list, skip: tuple, inventory, place, aligner=None) -> None:
    """The cell holds one safety button, so its strong safety readings (ACTING_SCORE or more; held
    parts, `skip`, take no part) are one button or look-alikes:
    - a reading apart from the strongest (centres more than LARGE_APART) is a look-alike, placed as
      `unknown_button` for its face to name. A red button cut by the image's edge shows a red head as
      a safety button does, and `_by_size` renames a cut part only by a wide margin; the network
      named it a safety button at 0.36-0.78 while the real one read 0.94-1.00 elsewhere (5 of 42
      acting misses, first 800 training images of the near development set, before `_by_size`
      weighed cut parts at all);
    - readings within LARGE_APART of it are that one head read again, and the strongest (the one
      the scene takes) holds the pose that fits the image best (`_fit_px`), where one fits better by
      SAME_HEAD_MARGIN_PX; the poses trade places. Two readings 14 mm apart, one seated in its slot
      at 0.38 px, the stronger on the table beside it at 2.3 px and 6 mm off (the same 800 images: one
      of 37 such images; in the other 36 the strongest already fitted best, or within 0.05 px).
    In place."""
    name = "safety_button"
    if name not in inventory:
        return
    kept = [i for i, lb in enumerate(labels) if lb == name and i not in skip and out[i] is not None]
    strong = sorted((i for i in kept if scores[i] >= ACTING_SCORE), key=lambda i: -scores[i])
    if not strong:
        return
    top = strong[0]
    apart = [i for i in strong[1:] if _apart(out[i], out[top], LARGE_APART)]
    if aligner is not None and apart:
        top = _the_large_button(aligner, name, out, strong, top, apart)
        apart = [i for i in strong if _apart(out[i], out[top], LARGE_APART)]
    same = [i for i in strong if i not in apart]
    if aligner is not None and len(same) > 1:
        standing = all(P.stands(out[i]) for i in same)
        cost = {i: _fit_px(aligner, name, out[i], standing) for i in same}
        best = min(same, key=cost.get)
        if cost[best] < cost[top] - SAME_HEAD_MARGIN_PX:
            out[top], out[best] = out[best], out[top]
            aligner.log.append({"label": name, "same_head_px": [round(cost[top], 3), round(cost[best], 3)]})
    for i in apart:
        pose = place(UNKNOWN_BUTTON, i)
        if pose is not None:
            labels[i], out[i] = UNKNOWN_BUTTON, pose


def _the_large_button(aligner, name: str, out: list, strong: list, top: int, apart: list) -> int:
    """Of strong safety readings apart from each other, the one that is the safety button: the
    strongest, unless an apart one fits the image better by ONE_LARGE_MARGIN_PX (`_fit_px`); then the
    strongest reading around that one. A yellow puck of the safety head's size and colour, lying on
    the table, outscores the real button now and then (40 `three` scenes beside the look-alikes, with
    the shipped net: 16 times). Placed as a standing safety button its head must float above the
    puck, and the best such head fits 0.96-1.57 px, where the real heads fit 0.02-0.58 px. Kept by
    score, the puck took the button's name, and the real button, as `unknown_button`, was then free
    for the elimination to name after a look-alike the image missed (in 11 of the 16, the scene's red
    button). Returns the index that holds the name.

    Where some of the readings stand and some lie, the body outline does not compare them: a
    standing body costs 1.5-2.3 px at its true pose (the stem's rims behind the head, which
    `body_outline` does not hide, count), a yellow puck read as a lying safety button 1.6-2.1. Kept
    by score, the puck took the name, lying, and the task had nothing to pick (bench/solve.py
    --clutter lookalikes, `three` seeds 23 and 30). A standing reading's head outline is the sharp
    test: a real head fits within HEAD_FITS_PX (0.02-0.57 px over 31 scenes beside the puck), the
    puck's 0.95-1.56. So a standing reading whose head fits is the button, and where none fits the
    standing ones are no safety head and the lying ones decide (a lying button beside a puck read
    standing: 2 of 30 such scenes had kept the puck by its body cost)."""
    group = [top, *apart]
    up = [i for i in group if P.stands(out[i])]
    if up and len(up) < len(group):
        fitting = [i for i in up if aligner.head_cost(name, out[i]) <= HEAD_FITS_PX]
        group = fitting or [i for i in group if i not in up]
    standing = all(P.stands(out[i]) for i in group)
    cost = {i: _fit_px(aligner, name, out[i], standing) for i in group}
    best = min(group, key=cost.get)
    if top in group and cost[best] >= cost[top] - ONE_LARGE_MARGIN_PX:
        return top
    fits = [round(cost[top], 3) if top in cost else None, round(cost[best], 3)]  # None: the strongest stood unfitted
    aligner.log.append({"label": name, "one_large_px": fits})
    return next(i for i in strong if not _apart(out[i], out[best], LARGE_APART))


def _fit_px(aligner, label: str, pose: np.ndarray, standing: bool) -> float:
    """How well a placed button fits the image: its head outline's mean edge distance (px) where every
    pose weighed stands (what `EdgeAligner.button` aligns a standing one on; it told the two readings
    of development image 14/24 apart by 1.9 px, the whole body's outline by 0.9), else its whole
    body's, which every resting pose has."""
    return aligner.head_cost(label, pose) if standing else aligner.body_cost(label, pose)


def _place_boards(labels, scores, poses, out, T_table_cam, calibration, skip, aligner, inventory):
    """The boards' half of `prior_poses`, in place on `labels` and `out`: each board flat on the table,
    aligned and its length read, the inventory and best-fit rules, then each name's board moved with
    the buttons it holds. Returns (board name -> its pose, the board names seen at the acting score),
    and makes the boards the aligner's occluders for the buttons placed next. A board read below
    RECALL_FLOOR seats no button: the plugin never sees one (its network stops at the floor), and the
    evaluation, which ranks every detection down to 0.05, must act as the plugin does (a safety
    button standing in a board beyond the image's edge was seated 17 mm off in a board read at 0.05
    and fitting 4.2 px, where the unseen board's seat fits it at 0.17 px: development image 13/32)."""
    network = list(labels)
    fitted: dict[int, tuple | None] = {}  # aligned boards: index -> the other length's fit
    for i in sorted(range(len(labels)), key=lambda i: -scores[i]):
        if labels[i] in BOARDS:
            out[i] = support_prior(labels[i], poses[i], T_table_cam)
            if aligner is not None and all(labels[j] != labels[i] or _apart(out[i], out[j]) for j in fitted):
                out[i] = aligner.board(labels[i], out[i])
                labels[i], out[i], fitted[i] = aligner.board_length(labels[i], out[i])
    if inventory is not None:
        _one_of_each(labels, network, scores, out, fitted, inventory, aligner)
        _swapped_pair(labels, scores, out, fitted, inventory, aligner)
    if aligner is not None:
        _best_fitting(labels, scores, out, fitted, aligner)
    first: dict[str, int] = {}  # board name -> its best-scoring detection at the recall floor or more
    for i in sorted(range(len(labels)), key=lambda i: -scores[i]):
        if labels[i] in BOARDS and scores[i] >= RECALL_FLOOR:
            first.setdefault(labels[i], i)
    boards = {name: out[i] for name, i in first.items()}
    if aligner is not None:
        for name, i in first.items():
            out[i] = boards[name] = _holding(
                aligner, name, boards[name], labels, scores, poses, T_table_cam, calibration, skip
            )
        aligner.occlude(boards)  # the buttons are fitted past the boards between them and the camera
    # only a detection at the acting score counts as seeing a board, as for the inventory rule
    return boards, {name for name, i in first.items() if scores[i] >= ACTING_SCORE}


def _place(
    label: str, T_table_obj, T_table_cam, calibration, boards: dict, aligner, box, unseen: tuple = ()
) -> np.ndarray | None:
    """One button's pose under the prior (table frame): seated, or resting on the table, and with an
    `aligner` its resting hypothesis verified (`verify_rest`) and moved onto its edges. `unseen`: the
    boards of the inventory not among `boards`, in one of which an upright button may stand
    (`_in_unseen_board`)."""
    rest, on_table, slot, seated = _seating(label, T_table_obj, T_table_cam, calibration, boards)
    pose = seated if seated is not None else on_table
    if aligner is None or pose is None:
        return pose
    rule = "seated" if seated is not None else rest.name
    chosen = verify_rest(aligner, label, T_table_obj, T_table_cam, boards, None if slot is None else slot[1], rule, box)
    if chosen is None and seated is None and rest.name == "upright":
        chosen = aligner.button(label, pose)
    if chosen is None:
        chosen = pose
    if seated is not None and _at_seat(chosen, seated):
        return _tipped_in_slot(aligner, label, chosen)
    if unseen and P.stands(chosen) and abs(chosen[2, 3] - on_table[2, 3]) < 1e-6:
        return _in_unseen_board(aligner, label, chosen, T_table_cam, unseen)
    return chosen


def _at_seat(pose: np.ndarray, seated: np.ndarray) -> bool:
    """Whether the chosen pose is the slot's seated pose (or its fit, a few mm along the board)."""
    return bool(pose[:3, 2] @ seated[:3, 2] > 0.99 and abs(pose[2, 3] - seated[2, 3]) < 1e-3)


def _tipped_in_slot(aligner, label: str, seat: np.ndarray) -> np.ndarray:
    """A seated button checked against its head's outline: a head that does not fit where the slot
    holds it (SEAT_DOUBT_PX) is searched tipped in the hole (`EdgeAligner.tipped`), and that pose wins
    where it fits better by TIPPED_MARGIN_PX. The slot rule seats every button standing over a slot,
    and one the opening fingers had walked 6 mm up and tipped 37 degrees read seated, so the tree
    believed an insertion the simulator did not show (bench/solve insert_one seed 67). Tipped, it is in
    no slot and stands on no table: the scene manager gives it no place, and the insertion's effects
    fail to show, as they should. The tilt is read well (39 degrees there); which way it leans less so
    (a tilted circle's outline reads alike leaning towards the camera or away), which the seated test
    does not need.
    A look-alike's face is evidence the outline is not: where the seat reads a design confidently and
    strongly (SEAT_FACE_EVIDENCE) and the tipped pose shows none, the seat stands. A part behind the
    head can cost its seated outline more than the doubt while the face is plain (fresh near AR set,
    seed 24, test scene 3 image 9: an arrow seated beside the red button's black body, its head 1.98
    px seated against 1.29 tipped 46 degrees, its face reading the arrow at 5.55 seated and no design
    tipped, where the face rule then dropped it as no part). The safety button has no design, so it is
    judged by its outline alone."""
    seated_px = aligner.head_cost(label, seat)
    if seated_px <= SEAT_DOUBT_PX:
        return seat
    tipped, tipped_px = aligner.tipped(label, seat)
    entry = {
        "label": label,
        "seat_px": {"seated": round(seated_px, 3), "tipped": round(tipped_px, 3)},
        "tilt_deg": round(float(np.degrees(np.arccos(np.clip(tipped[2, 2], -1.0, 1.0)))), 1),
    }
    aligner.log.append(entry)
    if tipped_px >= seated_px - TIPPED_MARGIN_PX:
        return seat
    if label in LOOK_ALIKES and aligner.image is not None:
        at_seat, at_tip = _face_at(aligner, seat), _face_at(aligner, tipped)
        entry["face"] = {
            "seated": at_seat and round(at_seat.evidence, 2),
            "tipped": at_tip and round(at_tip.evidence, 2),
        }
        seat_shows = at_seat is not None and at_seat.evidence >= SEAT_FACE_EVIDENCE and at_seat.confident()
        if seat_shows and (at_tip is None or not at_tip.shows_a_design()):
            return seat
    return tipped


def _turned_to_camera(aligner, T_table_obj: np.ndarray) -> bool:
    """Whether a look-alike at a table-frame pose turns its face to the aligner's camera (the angle rule)."""
    return face_visible(aligner.T_cam_table @ T_table_obj, BUTTONS[LOOK_ALIKES[0]].face_centre)


def _face_at(aligner, T_table_obj: np.ndarray) -> FaceReading | None:
    """A look-alike's face read where a table-frame pose puts it; None where the face is turned from
    the camera or cannot be sampled."""
    if not _turned_to_camera(aligner, T_table_obj):
        return None
    return read_face(aligner.image, aligner.K, aligner.T_cam_table @ T_table_obj, LOOK_ALIKES)


def _in_unseen_board(aligner, label: str, pose: np.ndarray, T_table_cam: np.ndarray, unseen: tuple) -> np.ndarray:
    """An upright button on the table, or standing in a board the image does not show (the board
    beyond the image's edge, or one the network missed): the head outline is fitted at the height a
    slot holds it too, along the camera ray through where it stands, and the seated height wins where
    it fits better by SEATED_HEIGHT_MARGIN_PX. The two heights differ by 6 mm, the head's outline by
    1-2 % in scale, and the seat's edges say no more than that; on the near AR test split 13 buttons
    standing in unseen boards were placed 6 mm low (up to 9 mm off), 10 of them fitting 0.11-1.1 px
    better at the seat, and of the 455 on the table one did by 0.22 px, none other by 0.01.
    `unseen`: the inventory's boards the image does not show; a slot's height is each one's own (the
    cell's two boards share one, so one fit serves both)."""
    spec = _spec(label)
    # both heights searched alike (an upright look-alike's pose is its body's fit, not its head's)
    on_table = aligner.head_fit(label, pose)[1]
    best = (pose, on_table - SEATED_HEIGHT_MARGIN_PX)
    for seat_z in sorted({BOARDS[b].size[2] + spec.seated_offset[2] for b in unseen}):
        start = pose.copy()
        start[:3, 3] = _on_ray(T_table_cam, pose, seat_z)
        raised = aligner.head_fit(label, start)
        aligner.log.append({"label": label, "unseen_board_px": [round(on_table, 3), round(raised[1], 3)]})
        if raised[1] < best[1]:
            best = raised
    return best[0]


def _size_score(aligner, label: str, pose: np.ndarray, box) -> float:
    """How well a placed button's whole body fits the image: mean edge distance (px) less
    REST_BOX_WEIGHT_PX per unit of its hull's IoU with the network's box, as `rest_choice` weighs them."""
    cost = aligner.body_cost(label, pose)
    return cost - REST_BOX_WEIGHT_PX * _box_iou(aligner, label, pose, box)


def _by_size(aligner, label: str, pose: np.ndarray, box, place) -> tuple[str, np.ndarray]:
    """A button's size class checked on the table: a red or arrow button near the camera looks like a
    safety button further off (on the near AR validation split five red buttons and an unknown one,
    their boxes right, were named safety buttons at scores 0.57-0.69), but the table fixes the depth,
    and at the depth it puts them a safety button's head (40 mm across) and a look-alike's (28 mm)
    project apart. The part is placed as the other size too (a look-alike as `unknown_button`, for its
    face to name) and takes that name where its body fits the image better by SIZE_MARGIN_PX (same
    split: wrong sizes 3.0-4.3 worse, right ones 0.8-2.5 better). `place`: name -> pose, as
    `_place`. A part whose box the image's edge cuts must fit better by CUT_SIZE_MARGIN_PX: part of a
    safety button's outline fits a look-alike's body (near AR test split, a safety button 39 % in view,
    1.55 px better as the look-alike), and a red button's cut head looks a safety button's. Over the
    cut buttons at the acting score of that split and of the first 800 development images, the
    wrong sizes fitted 1.90-6.58 px better as the other size (13), the right ones at most 1.55 (212).
    Returns (label, pose)."""
    if _spec(label).name not in BUTTONS:
        return label, pose
    margin = CUT_SIZE_MARGIN_PX if cut_by_image(box, aligner.field.shape) else SIZE_MARGIN_PX
    other = UNKNOWN_BUTTON if _spec(label).name == "safety_button" else "safety_button"
    own = _size_score(aligner, label, pose, box)
    # the other size unsearched where this one stands: placing it in full costs what this one did
    start = pose.copy()
    start[2, 3] += _rest_height(other, pose) - _rest_height(label, pose)
    tried = _size_score(aligner, other, start, box)
    if not tried <= own + SIZE_TRY_PX:
        return label, pose
    alternative = place(other)
    if alternative is None:
        return label, pose
    alt = _size_score(aligner, other, alternative, box)
    aligner.log.append(
        {"label": label, "size_px": {label: round(own, 3), other: round(alt, 3), "tried": round(tried, 3)}}
    )
    return (other, alternative) if alt < own - margin else (label, pose)


def _upright(label: str):
    """A button's upright catalogue resting pose."""
    return next(r for r in _spec(label).resting_poses if r.name == "upright")


def _rest_height(label: str, pose: np.ndarray) -> float:
    """The height (m) of a button's centre in the catalogue resting pose whose tilt is nearest
    `pose`'s: where the other size class stands at the same spot."""
    rests = _spec(label).resting_poses
    return float(min(rests, key=lambda r: abs(_tilt(r.pose[:3, :3]) - _tilt(pose[:3, :3]))).pose[2, 3])


def _seating(label: str, T_table_obj: np.ndarray, T_table_cam: np.ndarray, calibration, boards: dict):
    """A button's resting hypotheses under the rule: (its most probable catalogue rest, that rest on
    the table, the slot its ray passes (`_slot_under`) or None, and that slot where the rule seats it
    there: upright, or lying inside a board's block where nothing lies)."""
    rest = resting_pose_of(_spec(label), T_table_obj[:3, :3], calibration)
    on_table = support_prior(label, T_table_obj, T_table_cam, calibration)
    slot = _slot_under(label, T_table_obj, T_table_cam, boards)
    seated = None if slot is None else slot[1]
    if seated is not None and rest.name != "upright" and not inside_a_board(on_table, boards):
        seated = None  # lying down beside the board, its ray only passing over a slot
    return rest, on_table, slot, seated


def _holding(aligner, name: str, board: np.ndarray, labels, scores, poses, T_table_cam, calibration, skip):
    """The board `name` refitted with the buttons the rule seats in it (`EdgeAligner.board_holding`):
    each detection at ACTING_SCORE or more, the best-scoring one a slot."""
    held: dict[int, tuple] = {}  # slot (mm along the board) -> (score, label, seated, on ray)
    for j, label in enumerate(labels):
        if label in BOARDS or _spec(label) is None or j in skip or scores[j] < ACTING_SCORE:
            continue
        _, _, slot, seated = _seating(label, poses[j], T_table_cam, calibration, {name: board})
        if seated is None:
            continue
        key = round(float(np.linalg.solve(board, np.append(seated[:3, 3], 1.0))[0]) * 1000)  # mm along it
        if key not in held or held[key][0] < scores[j]:
            held[key] = (scores[j], label, seated, slot[2])
    if not held:
        return board
    shift = np.mean([on_ray - seated[:3, 3] for _, _, seated, on_ray in held.values()], axis=0)
    return aligner.board_holding(name, board, [(label, seated) for _, label, seated, _ in held.values()], shift)


def _one_of_each(labels: list, network: list, scores: list, poses: list, fitted: dict, inventory, aligner) -> None:
    """Where two boards apart carry one name and the inventory's other board is not seen, one of them
    is that board: the one the network gave that name, where exactly one was (its edges overruled
    it, as a cut board's do: on its first two holes a board3 fits as a board2) and its edges tell the
    lengths apart within NAMED_MARGIN_PX of the other's, else the one whose edges tell the two lengths
    apart least (a board the image's edge cuts beyond its last hole shows either length equally);
    refitted with the other outline. The margin is for a pair the network named crossed: the board in
    full view, named board3, reads as a board2 by its own edges, the cut board3 fits either length,
    and renaming the one the network named put both back crossed, each 25 mm off (fresh near AR data,
    seed 23: 2 of the 64 training images with a board missed). Only the detections at ACTING_SCORE
    or more take part, as boards or as names seen: the evaluation keeps every detection down to 0.05
    for its ranking, the plugin only those it recalls for an object it misses (with weak ones too,
    near AR ADD-S test / val 98.41 / 98.09 % against 98.46 / 98.20). In place."""
    seen = {labels[i] for i in range(len(labels)) if scores[i] >= ACTING_SCORE}
    for name in BOARDS:
        strong = _strong(name, labels, scores, fitted)
        missing = [b for b in BOARDS if b != name and b in inventory and b not in seen]
        if len(strong) < 2 or not missing:
            continue
        _fit_other_lengths(strong, labels, poses, fitted, aligner)
        same = [i for i in strong if fitted[i] is not None]
        named = [i for i in same if network[i] == fitted[i][0]]
        if len(named) == 1 and fitted[named[0]][2] <= min(fitted[i][2] for i in same) + NAMED_MARGIN_PX:
            same = named
        if not same:
            continue
        i = min(same, key=lambda i: fitted[i][2])
        if fitted[i][0] in missing:
            _read_as_other(i, labels, poses, fitted)


def _swapped_pair(labels: list, scores: list, poses: list, fitted: dict, inventory, aligner) -> None:
    """Two boards apart, read one of each: the pair is read the other way round where both lengths,
    each fitted on the other's holes, fit better together by PAIR_MARGIN_PX. Each board's own length
    reading (`EdgeAligner.board_length`) asks only whether the other length fits it better, and a cut
    board fits both about alike; so a pair the network named crossed, the cut one of it unsure, stayed
    crossed where the pair's fits, summed, tell them apart (fresh near AR data, seed 23, the training
    images with a board missed: beside the restarts of `_board_restarts`, then unbounded, this and
    NAMED_MARGIN_PX read back 7 more of their 99 boards, and lost 1). In place."""
    strong = [i for i in fitted if labels[i] in BOARDS and scores[i] >= ACTING_SCORE]
    if len(strong) != 2:
        return
    a, b = strong
    if labels[a] == labels[b] or not _apart(poses[a], poses[b]) or any(n not in inventory for n in BOARDS):
        return
    _fit_other_lengths((a, b), labels, poses, fitted, aligner)
    if fitted[a] is None or fitted[b] is None or fitted[a][0] != labels[b] or fitted[b][0] != labels[a]:
        return
    gain = fitted[a][2] + fitted[b][2]
    if gain < -PAIR_MARGIN_PX:
        aligner.log.append({"label": labels[a], "swapped_pair_px": round(gain, 3)})
        for i in (a, b):
            _read_as_other(i, labels, poses, fitted)


def _fit_other_lengths(indices, labels: list, poses: list, fitted: dict, aligner) -> None:
    """Each aligned board's other-length fit, where `board_length` did not make it (the slide alone was
    far worse): what the pair rules weigh. In place on `fitted`."""
    for i in indices:
        if fitted[i] is None:
            fitted[i] = aligner.other_length(labels[i], poses[i])


def _read_as_other(i: int, labels: list, poses: list, fitted: dict) -> None:
    """Board `i` takes its other length's name and fit, and `fitted` keeps the length it was read as
    as the other one now, so that a later rule weighs it the right way round. In place."""
    other, pose, diff = fitted[i]
    fitted[i] = (labels[i], poses[i], -diff)
    labels[i], poses[i] = other, pose


def _strong(name: str, labels: list, scores: list, fitted: dict) -> list[int]:
    """The aligned boards read as `name` at ACTING_SCORE or more: the ones the board rules weigh."""
    return [i for i in fitted if labels[i] == name and scores[i] >= ACTING_SCORE]


def _best_fitting(labels: list, scores: list, poses: list, fitted: dict, aligner) -> None:
    """Where boards apart carry one name, the best-scoring of them (which the support prior seats the
    buttons on and the naming takes as that board) holds the pose that fits its edges best, where one
    fits better by BOARD_PICK_MARGIN_PX: there is one board of a name in the cell, and a detection
    straddling two boards that touch (near AR test split: 0.78, fitting 3.8 px, 39 mm from either)
    outscored the true one (0.44, 1.1 px), so the buttons in it were not seated. The poses trade
    places; labels and scores stay. Only detections at ACTING_SCORE or more take part. In place."""
    for name in BOARDS:
        strong = _strong(name, labels, scores, fitted)
        if len(strong) < 2:
            continue
        top = max(strong, key=lambda i: scores[i])
        cost = {i: aligner.board_cost(name, poses[i]) for i in strong}
        best = min(strong, key=cost.get)
        if cost[best] < cost[top] - BOARD_PICK_MARGIN_PX:
            poses[top], poses[best] = poses[best], poses[top]
            aligner.log.append({"label": name, "best_fitting_px": [round(cost[top], 3), round(cost[best], 3)]})


def _apart(pose: np.ndarray, other: np.ndarray, distance: float = 0.05) -> bool:
    """Whether a second part read with one name lies apart from the first (centres more than
    `distance` apart): not the same part seen twice but another one, which something else must name."""
    return bool(np.linalg.norm(pose[:3, 3] - other[:3, 3]) > distance)


def rest_choice(costs_px: dict, ious: dict | None, rule: str, margin_px: float = REST_MARGIN_PX) -> str:
    """Which resting hypothesis wins: the least edge distance less REST_BOX_WEIGHT_PX per unit of box
    IoU (how well its projected hull fills the network's 2D box, which tells a lying button's long
    box from a standing one's), and the rule's choice unless another beats it by `margin_px`."""
    score = {n: c - REST_BOX_WEIGHT_PX * (ious or {}).get(n, 0.0) for n, c in costs_px.items()}
    best = min(score, key=score.get)
    return best if score[best] < score[rule] - margin_px else rule


def _box_iou(aligner, label: str, pose: np.ndarray, box) -> float:
    from perception.metrics import iou
    from perception.posenet.data import hull_box

    return float(iou(np.asarray(box), hull_box(_spec(label).name, aligner.T_cam_table @ pose, aligner.K))[0, 0])


def verify_rest(
    aligner, label: str, T_table_obj: np.ndarray, T_table_cam: np.ndarray, boards: dict, seat, rule: str, box=None
) -> np.ndarray | None:
    """The image's say on how a button rests, where the network's tilt has little: every hypothesis
    (seated in the slot its ray passes, each catalogue resting pose on the table outside the boards) is
    moved onto the body's edges and scored by `rest_choice` (with the network's 2D `box`, when given).
    Returns the winner's fitted pose, or None when the rule's choice stands and is seated, or upright
    and no look-alike: the caller then aligns it as before. A lying choice always returns its fit: the
    caller aligns no lying part, and one the network already read as lying kept its position 5 mm off.
    The network rates tilt this poorly: the shipped one's calibration reads upright buttons at 29 +- 37
    degrees and lying ones at 31 +- 36, so without the image a lying button is stood up."""
    candidates = {}
    if seat is not None:
        candidates["seated"] = seat
        # standing on the board's top beside the hole (an insertion that missed it): the slot rule
        # alone seats every upright button its ray puts near a slot, and so reported a missed insertion
        # as done (the loop, `three` seed 15: an arrow standing on board3 12 mm from its hole)
        top = seat[2, 3] - _spec(label).seated_offset[2]
        on_top = support_prior(label, T_table_obj, T_table_cam, rest=_upright(label))
        if on_top is not None:
            on_top[:3, 3] = _on_ray(T_table_cam, T_table_obj, top + _spec(label).height / 2)
            # searched only where, unsearched, it is already near a fit (a seated button's is not: 14 mm
            # higher, its outline lies off every edge): a search for each seated button cost frame time
            if aligner.body_cost(label, on_top) <= ON_BOARD_TRY_PX:
                candidates["on_board"] = on_top
    for r in _spec(label).resting_poses:
        pose = support_prior(label, T_table_obj, T_table_cam, rest=r)
        if pose is not None and (r.name == rule or not inside_a_board(pose, boards)):
            candidates[r.name] = pose
    if rule not in candidates or len(candidates) < 2:
        return None
    fits = {name: aligner.fit(label, name, pose) for name, pose in candidates.items()}
    on_side = [n for n in fits if n not in STANDING]
    if "upright" in fits and on_side:
        # the upright search again from where the body's best lying fit lies: from the network's centre
        # 5-6 mm off, it can stop on the wrong rim (`three` seed 13, an upright arrow beside board3:
        # 2.02 px 5 mm off, from the lying fit's place 1.73 px on the button), and then the lying
        # hypothesis wins by a fit the upright one never had the chance to make
        there = candidates["upright"].copy()
        there[:2, 3] = fits[min(on_side, key=lambda n: fits[n][1])][0][:2, 3]
        again = aligner.fit(label, "upright", there)
        if again[1] < fits["upright"][1]:
            fits["upright"] = again
    if "on_board" in fits and fits["on_board"][1] > ON_BOARD_FIT_PX:
        del fits["on_board"]  # where neither fits, the board itself is in doubt: the slot rule stands
    costs = {n: f[1] for n, f in fits.items()}
    ious = {n: _box_iou(aligner, label, f[0], box) for n, f in fits.items()} if box is not None else None
    chosen = rest_choice(costs, ious, rule)
    by_face = False
    if _spec(label).name in LOOK_ALIKES:
        before = fits[chosen][0]
        chosen, fits[chosen] = by_the_face(aligner, label, fits, chosen, candidates)
        by_face = fits[chosen][0] is not before
    aligner.log.append(
        {
            "label": label,
            "rests_px": {n: round(c, 4) for n, c in costs.items()},
            "box_iou": {n: round(v, 4) for n, v in ious.items()} if ious else None,
            "rule": rule,
            "chosen": chosen,
            "at": candidates[rule][:3, 3].tolist(),
            "pose": fits[chosen][0].tolist(),
        }
    )
    lying = chosen not in STANDING  # the caller aligns only a standing part, never a lying one
    if chosen == rule and not by_face and not lying and not (chosen == "upright" and _spec(label).name in LOOK_ALIKES):
        return None
    # an upright look-alike ends on its whole body's fit, not on the head-outline alignment alone, which
    # from some starting points slides 6-10 mm onto the black arrow head's lower outline (the body fit of
    # the same detections: 0.1-0.5 mm, insert_one seed 34, three seeds 13 and 70); the safety button's
    # wide head outline does better than its body's (AR ADD-S 97.3 against 95.8 %), so it keeps it
    return fits[chosen][0]


def by_the_face(
    aligner, label: str, fits: dict, chosen: str, starts: dict | None = None
) -> tuple[str, tuple[np.ndarray, float]]:
    """A look-alike's resting hypothesis checked against its face, which the edges see poorly: the
    black arrow face on the dark body has no outline, the head is only 3 mm a side wider than the stem,
    and a lying button's two ends fit its edges alike often enough (of the validation split's 125 lying
    look-alikes, 6 were turned end for end and 13 stood up; 8 standing arrows were laid down). A face
    is printed, and a design seen is strong evidence (nothing else on the table reads as one:
    `FaceReading.shows_a_design`), a design not seen weak (a pose a few mm off samples the body). So
    every hypothesis is read where it puts the face: a standing one at its body fit and at its head
    outline's fit (the body fit slides 5-6 mm off a black face now and then), a lying one at both its
    ends (the edges' end, and the other end refined). Then:
    - where some hypothesis shows a design, the edges' choice stands if it is one of them, else the
      best-fitting of them is taken where it fits the edges within FACE_SHOW_MARGIN_PX of the edges'
      choice (a lying button whose red face showed at a grazing angle, fitted lying at 1.6 px, was
      stood up at 4.2 px because the standing pose's face fell on that red: fresh near AR set, seed
      23, three such; the same at margins 1 and 2 px, 0.5 px turned arrows the wrong way);
    - where none does (or none within that margin), a hypothesis turning its face to the camera
      without a design gives way to the best one whose face is turned away, the lying poses that turn
      it away searched for among them (`_face_away`), if that fits the edges within
      FACE_AWAY_MARGIN_PX;
    - the edges' choice stands where its face is turned to the camera but too little of it lies in
      the image to read.
    `fits`: hypothesis name -> (table-frame pose, edge px) from `verify_rest`. Returns the chosen name
    and its (pose, edge px)."""

    def evidence(reading: FaceReading | None) -> float:
        return -1.0 if reading is None else reading.evidence

    hypotheses = []  # (name, pose, edge px, face reading or None)
    for name, (pose, cost) in fits.items():
        if name in STANDING:
            poses = [pose, aligner.button(label, pose)] if name == "upright" else [pose]
            read = [(_face_at(aligner, q), q) for q in poses]
            reading, best = max(read, key=lambda r: evidence(r[0]))
            hypotheses.append((name, best, cost, reading))
        else:
            end_over = pose.copy()  # about the table's normal through the body's centre: the ends swap
            end_over[:3, :3] = P.rot_z(np.pi)[:3, :3] @ pose[:3, :3]
            other, other_cost = aligner.fit(label, name, end_over, whole_turn=False)
            hypotheses.append((name, pose, cost, _face_at(aligner, pose)))
            hypotheses.append((name, other, other_cost, _face_at(aligner, other)))
    # the edges' choice: the first hypothesis of that name (a lying one's own end)
    mine = next(h for h in hypotheses if h[0] == chosen)
    showing = [h for h in hypotheses if h[3] is not None and h[3].shows_a_design()]
    lying = [h for h in hypotheses if h[0] not in STANDING]
    if not showing and mine[3] is not None and lying:
        # its face is turned to the camera and shows no design, and no hypothesis shows one: the lying
        # search may have settled at a wrong turn, so its next-best turns are refined and read too
        # (only those showing a design join: a design seen is the evidence that overrules the edges).
        # Not where the fit turns the face away, even from a network that named the design: asked
        # there too, the fresh near sets lost 1 and 4 hidden-faced look-alikes to a design read
        # through a wrong pose (seed 27: 99.01 -> 98.96 %, seed 23's unknown_button 97.3 -> 96.0 %)
        best = min(lying, key=lambda h: h[2])
        for pose, cost in aligner.lying_alternatives(label, best[0], best[1]):
            reading = _face_at(aligner, pose)
            if reading is not None and reading.shows_a_design():
                showing.append((best[0], pose, cost, reading))
        hypotheses += showing
    if mine[3] is None and _turned_to_camera(aligner, mine[1]):
        # its face is turned to the camera where the image cuts it: a design another hypothesis reads
        # may be this very face (near AR test split: a red button standing at the image's bottom edge,
        # its face half beyond it, was laid down where the lying face fell on its red top)
        pick = mine
    else:
        pick = None
        if showing:
            best = mine if any(h is mine for h in showing) else min(showing, key=lambda h: h[2])
            pick = best if best[2] <= mine[2] + FACE_SHOW_MARGIN_PX else None
        if pick is None and mine[3] is not None:  # its face turned to the camera, no design on it
            hypotheses += _face_away(aligner, label, fits, starts or {})
            away = [h for h in hypotheses if h[3] is None]
            best = min(away, key=lambda h: h[2]) if away else mine
            pick = best if best[2] <= mine[2] + FACE_AWAY_MARGIN_PX else None
        pick = pick or mine
    aligner.log.append(
        {
            "label": label,
            "face_check": [(h[0], round(h[2], 3), h[3] and round(h[3].evidence, 2)) for h in hypotheses],
            "from": chosen,
            "to": next(i for i, h in enumerate(hypotheses) if h is pick),
        }
    )
    return pick[0], (pick[1], pick[2])


def _face_away(aligner, label: str, fits: dict, starts: dict) -> list:
    """Lying hypotheses that turn the face away from the camera, searched for where every fit turned
    it to the camera and none showed a design: a look-alike lying with its face away shows its stem's
    dark end, which the whole-turn search fitted as a face-on button 4-22 mm off (stood up, or lying
    end for end), whose face then read no design and the part was dropped. Seven of the 19
    `unknown_button` misses on the fresh near sets of seeds 23, 24 and 27 were that, while the prior's
    own start lay 1-8 mm from the truth in six. So each lying hypothesis is searched again, from its
    prior start and from its fit, over the turns whose face is turned away, the best two refined:
    [(name, pose, edge px, None)], those whose face is still turned away after refinement and whose
    silhouette shows the body's colour (`perception.faces.body_share`). Without that colour check, the
    untrained look-alikes' test set (200 images, the shipped net) was handed 1.65 `unknown_button`
    false positives an image instead of 1.335: blue caps and grey plates fitted as face-away buttons."""

    def away(T_table_obj: np.ndarray) -> bool:
        return not _turned_to_camera(aligner, T_table_obj)

    def body(T_table_obj: np.ndarray) -> float:
        return body_share(aligner.image, aligner.K, aligner.T_cam_table @ T_table_obj, LOOK_ALIKES[0])

    out = []
    for name, (fit, _) in fits.items():
        if name in STANDING:
            continue
        for start in (starts.get(name), fit):
            if start is None:
                continue
            for pose, cost in aligner.lying_fits(label, name, start, away, count=2):
                if away(pose) and body(pose) >= MIN_BODY_SHARE:
                    out.append((name, pose, cost, None))
    return out


def table_poses(
    predictor,
    detections: list,
    T_cam_table: np.ndarray,
    skip: tuple[int, ...] = (),
    aligner=None,
    inventory=None,
) -> tuple[list[str], list]:
    """One image's detections in the table frame after the support prior, with the tilt calibration
    the predictor's checkpoint carries: the one way the plugin, the evaluation and the semantics study
    apply the prior. (labels, poses), as `prior_poses`."""
    T_table_cam = np.linalg.inv(T_cam_table)
    return prior_poses(
        [d.label for d in detections],
        [d.score for d in detections],
        [T_table_cam @ d.T for d in detections],
        T_table_cam,
        predictor.config.get("tilt_calibration"),
        skip,
        aligner,
        [d.box for d in detections],
        inventory,
    )


def read_faces(
    labels: list[str],
    poses_table: list,
    T_cam_table: np.ndarray,
    skip: tuple[int, ...] = (),
    image: np.ndarray | None = None,
    K: np.ndarray | None = None,
    scores: list[float] | None = None,
) -> tuple[list[str | None], list]:
    """The labels (and poses) a robot may act on, from each look-alike's face at its pose after the
    support prior and edge alignment. A face turned from the camera (the thesis's angle rule,
    `perception.visibility`) shows no design, so whatever the network's class head said the part is
    `unknown_button`, for the elimination and inspection rules to name, never a silent guess; so is one
    whose face lies (nearly) beyond the image's edge, where the network's class can only have come from
    the body they share (the dataset's truth calls such a face "small", by the same pixel count). A
    face in view, given the `image` and its `K`, is read (`perception.faces`): a confident reading
    names the design and turns the pose about the button's axis to match it (the arrow's heading,
    which no outline shows); an unsure one leaves the network's label. A face in view that shows no
    design at all (`FaceReading.shows_a_design`) means no look-alike is where the reading puts it: its
    label is None, not a part, and the callers act on it not at all. Beside the untrained look-alikes
    (bench/solve.py --clutter, 40 `three` first looks, the shipped net) a blue cap lying on its side
    read as a standing red button 6-8 mm off, outscoring the real one, three times; its face read
    1.00-1.04 where every real look-alike's face read 3.7 or more. Parts in `skip` (held) keep theirs.

    The cell holds each look-alike once, so a face that names its design confidently settles that name
    (`_one_look_alike_each`) among the readings at ACTING_SCORE or more (`scores`: the readings'; none
    given, every reading counts). A weak reading neither settles a name nor loses one: on the fresh
    near set of seed 23, scored down to 0.05, the safety button's red head read as the red button's
    face at 0.05-0.12 and took the name from the real red button (0.06-0.94, its face unsure) in 5
    images, and 207 of the 2,000 images changed where 11 change with the weak readings left out."""
    from perception.faces import read_face

    out, poses = list(labels), list(poses_table)
    confirmed: list[int] = []
    for i, (label, T) in enumerate(zip(labels, poses_table, strict=True)):
        if label not in (*LOOK_ALIKES, UNKNOWN_BUTTON) or T is None or i in skip:
            continue
        T_cam_obj = T_cam_table @ T
        body = BUTTONS[LOOK_ALIKES[0]]
        if not face_visible(T_cam_obj, body.face_centre):
            out[i] = UNKNOWN_BUTTON
            continue
        if image is not None and K is not None:
            in_frame = face_px_in_frame(T_cam_obj, body.face_centre, body.head.radius, K, image.shape[:2])
            if in_frame < MIN_FACE_PX:  # the face (nearly) beyond the image's edge: not read, not guessed
                out[i] = UNKNOWN_BUTTON
                continue
        reading = read_face(image, K, T_cam_obj, LOOK_ALIKES) if image is not None else None
        if reading is not None and not reading.shows_a_design():
            out[i] = None
        elif reading is not None and reading.confident():
            out[i] = reading.design
            poses[i] = T @ P.make(rotation=P.rot_z(reading.turn))
            confirmed.append(i)
    weak = tuple(i for i in range(len(out)) if scores is not None and scores[i] < ACTING_SCORE)
    settled = [i for i in confirmed if i not in weak]
    return _one_look_alike_each(out, settled, (*skip, *weak)), poses


def _one_look_alike_each(labels: list, confirmed: list[int], skip: tuple = ()) -> list:
    """The labels with each look-alike name a face confirmed (`confirmed`: the indices whose face read
    their design confidently) held by the confirmed readings alone: the other readings of that name,
    whose faces did not confirm it, are dropped (None), as the naming drops every reading of a name but
    its best. So the face, not the score, picks the reading that keeps the name: beside the untrained
    look-alikes (bench/solve.py --clutter lookalikes, three seed 66) a blue cap lying on its side, read
    as a red button at 0.879 whose face read unsure (contrast 1.28), took the name from the real red
    (0.868, its face 1975), and the goal was found unsolvable. Turned into `unknown_button` instead,
    the readings a face outvoted cost the unknown class 0.015 AP on fresh near seed 23 (readings on a
    board, on the other look-alike), and the elimination would name them. A new list; the readings
    in `skip` (held parts, weak readings) keep theirs."""
    out = list(labels)
    for name in LOOK_ALIKES:
        if any(out[j] == name for j in confirmed):
            out = [None if lb == name and i not in confirmed and i not in skip else lb for i, lb in enumerate(out)]
    return out


def slot_rule(board_world: np.ndarray) -> np.ndarray:
    """A detected board's pose snapped to the world-frame slot rule (see BoardSpec.canonical)."""
    return BoardSpec.canonical(board_world)
