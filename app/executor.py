"""The cell as the behaviour tree's executor: perception in, re-targeted moves and gripper commands out.

Moves are re-targeted from the taught relative pose onto the reference object's pose as perceived at
the last perception; what the robot believes it holds is what the action meant to grasp, confirmed by
the finger width; nothing here reads a simulator pose except through the oracle plugin.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.cell import PERCEIVE_Q, Cell
from app.faults import FaultInjector
from app.inspection import apply_identities
from app.scene import cell_region
from domains import pose as P
from domains.buttons.catalogue import BOARDS, BUTTONS, LOOK_ALIKES, UNKNOWN_BUTTON, seen_as, slot_board
from domains.learn import WORLD, Move
from perception.looks import fuse
from perception.plugin import Detection, Observation, Perception
from perception.scene import MIN_HELD_WIDTH, SceneManager
from skills.ik import UnreachableError
from skills.motion import CollisionError
from skills.robot_model import FINGER_STROKE


def retarget(ref_pose: np.ndarray, relative: np.ndarray, symmetric: bool, world_yaw: float) -> np.ndarray:
    """Tool target = reference pose x taught relative pose.

    For a reference that is symmetric about its z axis (a button), its perceived yaw carries no
    information, so the reference is turned about its own axis until the tool's heading matches the
    heading it had when taught: the same grasp, with no needless wrist turn.
    """
    target = ref_pose @ relative
    if not symmetric:
        return target
    turn = world_yaw - P.yaw(target)
    spun = ref_pose @ P.make(rotation=P.rot_z(turn)) @ relative
    # The tool heading responds to the spin exactly only for an upright reference; one refinement fixes tilt.
    turn += world_yaw - P.yaw(spun)
    return ref_pose @ P.make(rotation=P.rot_z(turn)) @ relative


def _wide_open(width: float) -> bool:
    """Fingers this open hold nothing: within MIN_RELEASE_OPENING of their full stroke."""
    return width >= OPEN_WIDTH - MIN_RELEASE_OPENING


def _height_above(target: np.ndarray, reached: np.ndarray) -> float:
    """How far short of `target` the tool stopped along its own axis (tool z points into the part)."""
    return float(-(P.inverse(target) @ reached)[2, 3])


def observe(cell: Cell, with_image: bool = True, believed_held: str | None = None) -> Observation:
    """What perception may be given in this cell: the camera's frame and calibration, the scene file's
    inventory and markers, the robot's own signals, and what the executor believes it holds."""
    frame = cell.camera().frame() if with_image else None
    return Observation(
        inventory=tuple(cell.scene.object_names),
        image=None if frame is None else frame.rgb,
        intrinsics=cell.scene.camera.intrinsics,
        camera_pose=cell.camera_pose,
        marker_pose=cell.calibrated_marker_pose(),
        markers=cell.calibrated_marker_layout(),
        workspace=cell_region(),
        joint_angles=cell.backend.q(),
        finger_width=cell.backend.gripper_width(),
        believed_held=believed_held,
        time=cell.sim_time,
    )


HELD_READING = 0.03  # m: a reading this close to where the held part is believed is that part, in the hand
MIN_RELEASE_OPENING = 0.002  # m: fingers that open less than this from the part's width are still on it
OPEN_WIDTH = 2 * FINGER_STROKE  # m: the fingers' full opening
JAM_HEIGHT = 0.0015  # m: a guarded descent that stops higher than this above its target is a jam
RETREAT = 0.05  # m straight up after a jam, before anything else moves
# m: spiral rings tried after a jam, 0.8 mm apart (the chamfer is 1.5 mm). Out to 6.4 mm since session 45
# (under 3 mm of perception error stems landed 6-9 mm off their holes, past the 3.2 mm rings of sessions
# 27-44), and to 8 mm since session 47: a 1 mm / 0.5 degree error in the marker's calibration put the
# safety button's stem 6.8-7.1 mm off (posenet through the sensor, `three` seed 9; its big head is held
# 5.5 mm off the tool, the pick's error along the pads). A stem 8 mm off still stands on the board: the
# holes are 30 mm from its edges.
SEARCH_RADII = tuple(0.0008 * k for k in range(1, 11))
# m between neighbouring tries along a ring. A stem enters the chamfer from 2 mm off its hole (11 mm stem
# radius, 13 mm at the chamfer's top); eight tries a ring left 5 mm between them at 6.4 mm, and half the
# points 7.1 mm off were 1.5-1.9 mm from the nearest. With 2 mm along and 0.8 mm across, no point out to
# 8.5 mm is more than 1.1 mm from a try (152 tries, 64 before).
SEARCH_SPACING = 0.002


def search_pattern() -> list[tuple[float, float]]:
    """The hole search's lateral tries (m, in the tool frame), ring by ring outwards: at least eight a
    ring and no further apart than SEARCH_SPACING, each ring turned against the last so the tries do
    not line up along spokes."""
    tries = []
    for radius in SEARCH_RADII:
        n = max(8, int(np.ceil(2 * np.pi * radius / SEARCH_SPACING)))
        for a in np.arange(n) * 2 * np.pi / n + radius * 400:
            tries.append((radius * np.cos(a), radius * np.sin(a)))
    return tries


SEARCH_LIFT = 0.004  # m over the height the jam stopped at, where each try starts: clear of the rim
# m lifted, the part still held, before the fingers open on a part a guarded descent set down: it is let
# go unloaded. Pressed onto its seat, a part tilted a degree in the grasp wedges its rim 0.3-0.7 mm into
# the board, and the opening fingers' friction then walks it up out of the hole (oracle, bench/solve
# three seed 82: the safety button 5 mm up and 13 degrees over when the fingers were open). The stem is
# 14 mm into the hole, so 1 mm up keeps it there.
EASE_OFF = 0.001
# Where one look leaves a button standing nowhere (`CellExecutor._standing_nowhere`), this many more are
# taken, LOOK_GAP s apart (a new camera frame), and fused (`perception.looks.fuse`)
EXTRA_LOOKS = 2
LOOK_GAP = 0.05


@dataclass
class CellExecutor:
    cell: Cell
    perception: Perception
    scene: SceneManager
    faults: FaultInjector | None = None
    believed_held: str | None = None
    detections: list[Detection] = field(default_factory=list)
    perceptions: int = 0
    events: list[dict] = field(default_factory=list)
    references: dict[int, str] = field(default_factory=dict)  # action index -> its first reference object
    use_perceive_pose: bool = True  # off only while a person holds the arm (kinesthetic teaching)
    released: str | None = None  # the part the last `open` let go of
    on_perceive: object = None  # callable(observation, detections, state) after every perception
    identities: dict = field(default_factory=dict)  # look-alike -> where it was put back once identified
    last_grasp_pose: np.ndarray | None = None  # the tool pose at the last closing that held a part
    set_down: str | None = None  # the reference of the guarded descent that last set the held part down
    grip: tuple[str, np.ndarray] | None = None  # the held part's geometry and its believed pose in the tool frame
    let_go: tuple[str, str, np.ndarray] | None = None  # (name, geometry, pose) of a part let go, until perceived
    # m, world: where the last hole the search found lay from where it was believed (`_search_hole`)
    hole_offset: np.ndarray | None = None
    _fresh: bool = False
    _state: frozenset = frozenset()
    _started: set = field(default_factory=set)

    # -- perception ---------------------------------------------------------------------------
    def observation(self, with_image: bool) -> Observation:
        if self.believed_held is not None and _wide_open(self.cell.backend.gripper_width()):
            # fingers wide open hold nothing, whatever the last release said (one that stuck and came free)
            self.released, self.believed_held, self.grip = self.believed_held, None, None
        return observe(self.cell, with_image, self.believed_held)

    def go_to_perceive_pose(self) -> None:
        """Out of the camera's view of the workspace before looking (a no-op when already there)."""
        if self.use_perceive_pose and np.max(np.abs(self.cell.backend.q() - PERCEIVE_Q)) > 1e-3:
            try:
                self.cell.motion.move_joints(PERCEIVE_Q, "perceive_pose", check=self.checks())
            except CollisionError as exc:  # look from where the arm is rather than hit something
                self.events.append({"event": "refused", "label": "perceive_pose", "why": str(exc)})

    def perceive(self, action: int = 0) -> frozenset:
        """State from fresh perception, taken from the perceive pose; cached until the robot next moves."""
        if self._fresh:
            return self._state
        self.go_to_perceive_pose()
        needs_image = not self.perception.uses_simulator_truth
        obs = self.observation(with_image=needs_image)
        truth = self.cell if self.perception.uses_simulator_truth else None
        self.detections = self.perception.perceive(obs, truth)
        stray = self._standing_nowhere(self.detections)
        if stray:
            looks = [self.detections]
            for _ in range(EXTRA_LOOKS):
                self.cell.wait(LOOK_GAP)
                obs = self.observation(with_image=needs_image)
                looks.append(self.perception.perceive(obs, truth))
            self.events.append({"event": "looked again", "looks": len(looks), "for": stray})
            self.detections = fuse(looks)
        if self.faults is not None and action:
            self.detections = self.faults.perception(action, self.detections, self.references.get(action))
        self.detections = apply_identities(self.detections, self.identities, obs.inventory)
        self.let_go = None
        if self.believed_held is not None and obs.finger_width < MIN_HELD_WIDTH:
            self.events.append({"event": "lost grasp", "object": self.believed_held})
            self.believed_held, self.grip = None, None
            # The fingers closed on nothing: open them, so the next pick starts as it was taught.
            self.cell.backend.open_gripper()
            obs = self.observation(with_image=needs_image)
        self._state = self.scene.state(self.detections, self.believed_held, obs.finger_width)
        self._fresh = True
        self.perceptions += 1
        if self.on_perceive is not None:  # an episode recorder: it sees what perception saw, nothing more
            self.on_perceive(obs, self.detections, self._state)
        return self._state

    def _standing_nowhere(self, detections: list[Detection]) -> list[str]:
        """Buttons seen standing upright where the state gives them no place: neither on the table nor
        in a seat (a seated one read a few mm off its seat's height). Lying ones are left out: one look
        tells a lying button well, and it has no place whatever the looks say."""
        stray = self.scene.unlocated(detections, self.believed_held)
        return [d.name for d in detections if d.name in stray and self.scene.upright(d.pose)]

    def perceived_pose(self, name: str) -> np.ndarray | None:
        if name in BUTTONS or name in BOARDS:
            for d in self.detections:
                if d.name == name:
                    return self._at_rest(name, d.pose)
            return None
        board = slot_board(name)
        board_pose = self.perceived_pose(board.name)
        return None if board_pose is None else self._seat_with_its_button(name, board.slot_poses(board_pose)[name])

    def _at_rest(self, name: str, pose: np.ndarray) -> np.ndarray:
        """A part as it can only stand: a board lies flat on the table, and a button the state puts on
        the table or in a slot stands upright, so a reading's tilt away from the table's normal is the
        reading's error, not the part's. Moves are re-targeted onto these poses: a grasp aimed along a
        tilted reading takes an upright part tilted in the hand, and an insertion aimed along a tilted
        slot wedges the stem (0.5 mm of clearance over 14 mm: 2 degrees) where the lateral search cannot
        free it. Position and heading are the reading's; posenet's support prior already reads these
        rests, so its poses do not move."""
        standing = name in BOARDS or any(
            a.args[0] == name for a in self._state if a.predicate in ("is_on_table", "is_button_in_slot")
        )
        if not standing:
            return pose
        out = pose.copy()
        out[:3, :3] = P.rot_z(P.yaw(pose))
        return out

    def _seat_with_its_button(self, slot: str, pose: np.ndarray) -> np.ndarray:
        """A slot the state says a button is seated in, placed by both readings: the board's, and the
        button's less its seated offset (the hole holds the button to 0.5 mm, so each says where the
        slot is). With errors of their own, their mean errs less than either (by sqrt 2 where they err
        alike, as the oracle's noise does); a take-out's grasp is taught relative to the slot. Where
        perception already seats the button on the board's slot (posenet's support prior), the two
        agree and nothing moves."""
        button = next(
            (a.args[0] for a in self._state if a.predicate == "is_button_in_slot" and a.args[1] == slot), None
        )
        seen = None if button is None else self.perceived_pose(button)
        if seen is None:
            return pose
        out = pose.copy()
        out[:3, 3] = (pose[:3, 3] + seen[:3, 3] - pose[:3, :3] @ BUTTONS[button].seated_offset) / 2
        return out

    # -- acting -------------------------------------------------------------------------------
    def believed_objects(self) -> dict[str, tuple[str, np.ndarray]]:
        """Everything the robot believes stands in the cell: name -> (geometry, world pose), from the
        last perception, with the part let go since then where the hand left it, and the part in the
        hand where the grasp put it (a reading near it is that part, seen in the hand). A second
        reading of one name is kept as `name (2)`: an obstacle like any other."""
        in_hand = None
        if self.believed_held is not None and self.grip is not None:
            in_hand = self.cell.backend.tcp_pose() @ self.grip[1]
        out: dict[str, tuple[str, np.ndarray]] = {}
        for d in self.detections:
            if in_hand is not None and np.linalg.norm(d.pose[:3, 3] - in_hand[:3, 3]) < HELD_READING:
                continue
            name = d.name or d.label
            if name == self.believed_held and in_hand is not None:
                continue  # its old place: it is in the hand now
            key, k = name, 2
            while key in out:
                key, k = f"{name} ({k})", k + 1
            out[key] = (d.label, d.pose)
        if self.let_go is not None:
            out[self.let_go[0]] = self.let_go[1:]
        if in_hand is not None:
            out[self.believed_held] = (self.grip[0], in_hand)
        return out

    def checks(self, ref: str | None = None):
        """The collision policy for a move, checked against the robot's world model (the fixed cell and
        the believed objects, never the simulator's bodies): transits may touch nothing; the taught
        straight-line moves may touch the part at hand (the reference, the board of a reference slot,
        and any button believed within 5 cm of the tool as the move starts: the one being grasped or
        just released), and a held part may touch those and the table it is lifted from."""
        objects = self.believed_objects()
        near = {seen_as(ref)} if ref and ref != WORLD else set()
        tcp = self.cell.backend.tcp_pose()[:3, 3]
        near |= {b for b in (self.believed_held, self.released) if b}  # the part in hand or just let go
        for name, (geometry, pose) in objects.items():
            if (geometry in BUTTONS or geometry == UNKNOWN_BUTTON) and np.linalg.norm(pose[:3, 3] - tcp) < 0.05:
                near.add(name)
        model = self.cell.model
        held = self.believed_held if self.grip is not None else None  # carried only where the grasp put it
        model.sync(self.cell.backend.q(), self.cell.backend.gripper_width(), objects, held)

        def check(trajectory, linear: bool):
            if not linear:
                return model.check(trajectory)
            return model.check(trajectory, frozenset(near), frozenset(near | {"table"}))

        return check

    def move(self, step: Move, bindings: dict[str, str], label: str, action: int = 0) -> str | None:
        ref = bindings.get(step.ref, step.ref)
        if action and action not in self._started:
            self._started.add(action)
            if self.faults is not None:
                self.faults.before_moves(action, self.cell, ref if ref != WORLD else None)
        if ref == WORLD:
            target = step.relative
        else:
            # Poses as perceived at the action's start (its precondition check): a held reference moves
            # with the tool, and the taught motion was recorded against where it stood.
            ref_pose = self.perceived_pose(ref)
            if ref_pose is None:
                return f"{label}: reference {ref} is not perceived"
            target = retarget(ref_pose, step.relative, ref in BUTTONS, step.world_yaw)
        self._fresh = False
        self.set_down = None
        descending = target[2, 3] < self.cell.backend.tcp_pose()[2, 3] - 1e-3
        guarded = step.mode == "linear" and self.believed_held is not None and descending
        try:
            if guarded:
                if self.faults is not None:
                    target = P.make(self.faults.insertion_offset(action)) @ target
                result, force = self.cell.motion.move_guarded(target, label, check=self.checks(ref))
            elif step.mode == "linear":
                result = self.cell.motion.move_linear(target, label, check=self.checks(ref))
            else:
                result = self.cell.motion.move_to(target, label, check=self.checks(ref))
        except (UnreachableError, CollisionError, ValueError) as exc:
            self.events.append({"event": "refused", "label": label, "why": str(exc)})
            return str(exc)
        self.events.append({"event": "move", "label": label, "error_mm": result.position_error * 1000})
        if guarded:  # the held part ended on (or over) its seat: let go, it is eased off first
            self.set_down = ref
        if guarded and result.stopped_early:
            above = _height_above(target, result.reached)
            if above > JAM_HEIGHT:
                self.events.append({"event": "jammed", "label": label, "above_mm": above * 1000, "force_N": force})
                found = self._search_hole(target, label, ref, above)
                if found is not None:
                    offset, tries = found
                    self.events.append(
                        {"event": "found the hole", "label": label, "offset_mm": offset * 1000, "tries": tries}
                    )
                    return None
                self.set_down = None  # backed off: the part hangs in the air
                stuck = self._back_off("retreat from jam", ref)
                return f"{label}: jammed {above * 1000:.1f} mm above the seat with {force:.0f} N on the wrist{stuck}"
            return None  # stopped on its seat: the force is the seat pushing back
        if step.mode == "linear" and not descending and self.believed_held is not None and self.faults is not None:
            self.faults.after_lift(action, self.cell)
        if not result.ok:
            return (
                f"{label}: ended {result.position_error * 1000:.1f} mm / "
                f"{np.degrees(result.rotation_error):.2f} deg from its target"
            )
        return None

    def _back_off(self, name: str, ref: str | None) -> str:
        """Straight up after a failed grasp or insertion, under the same collision policy as any move. A
        refused retreat (the fingers already closer to a part than the margin) leaves the arm where it
        is and is said in the failure, so the next move is checked from there rather than excused."""
        up = P.make((0, 0, RETREAT)) @ self.cell.backend.tcp_pose()
        try:
            self.cell.motion.move_linear(up, name, check=self.checks(ref))
        except (UnreachableError, CollisionError, ValueError) as exc:
            self.events.append({"event": "refused", "label": name, "why": str(exc)})
            return f"; the arm stays there ({exc})"
        return ""

    def _ease_off(self) -> None:
        """EASE_OFF straight up before letting go of a part set down on its seat; a refused move (the
        policy's margin) leaves it pressed, and is said."""
        up = P.make((0, 0, EASE_OFF)) @ self.cell.backend.tcp_pose()
        try:
            self.cell.motion.move_linear(up, "ease off before opening", check=self.checks(self.set_down))
        except (UnreachableError, CollisionError, ValueError) as exc:
            self.events.append({"event": "refused", "label": "ease off before opening", "why": str(exc)})
        self.set_down = None

    def _search_hole(self, target: np.ndarray, label: str, ref: str, jammed_above: float) -> tuple[float, int] | None:
        """The fitter's way with a peg that meets the rim: back off a few millimetres and feel for the
        hole on a widening spiral of guarded descents around the target, using only the wrist force and
        the tool height. Returns the lateral offset (m) that went in and the tries it took, or None.
        Each try starts SEARCH_LIFT above where the jam stopped, not above the seat: a stem on the rim
        stops 10-15 mm up (it is 14 mm long), and an unguarded move to a few millimetres over the seat
        pushed the jammed part down through the fingers instead (oracle 1 mm, `three` seeds 6, 15 and
        16: 13-15 mm of slip in the grasp, the tool at the seat's height read as found, the part left
        on the rim and tipped when let go).
        Where an earlier search this episode found its hole, the first try is that hole's offset from
        where it was believed: an error the whole perceived cell shares (the table marker's calibration
        against the robot's base) puts every hole about as far off, and the arm's own joints measured
        it. It pays less than that suggests: each grasp holds its part off the tool by its own pick
        error, so the holes share only part of their offset (sensor + a 1 mm / 0.5 degree calibration
        error, 108 episodes: 18 of 138 holes found at the first try)."""
        # lateral in the tool frame, which points along the slot axis
        tries = [(float(np.hypot(x, y)), target @ P.make((x, y, 0.0))) for x, y in search_pattern()]
        if self.hole_offset is not None:  # in the world frame, where the shared error lies
            tries.insert(0, (float(np.linalg.norm(self.hole_offset)), P.make(self.hole_offset) @ target))
        for k, (radius, trial) in enumerate(tries, 1):
            above = P.make((0, 0, jammed_above + SEARCH_LIFT)) @ trial
            try:
                self.cell.motion.move_linear(above, f"{label} (search)", check=self.checks(ref))
                result, _ = self.cell.motion.move_guarded(trial, f"{label} (search)", check=self.checks(ref))
            except (CollisionError, ValueError):
                continue
            if _height_above(trial, result.reached) <= JAM_HEIGHT:
                offset = trial[:3, 3] - target[:3, 3]
                self.hole_offset = np.array([offset[0], offset[1], 0.0])
                return radius, k
        return None

    def gripper(self, command: str, expect: str | None, action: int = 0) -> str | None:
        self._fresh = False
        if command == "open":
            if self.believed_held in LOOK_ALIKES:  # it stays where it is let go: remember which it is
                self.identities[self.believed_held] = self.cell.backend.tcp_pose()[:3, 3].copy()
            if self.set_down is not None and self.believed_held is not None:
                self._ease_off()
            holding = self.cell.backend.gripper_width()
            if self.faults is None or not self.faults.valve_stuck(action):
                self.cell.backend.open_gripper()
            opened = self.cell.backend.gripper_width()
            if self.believed_held is not None and opened < holding + MIN_RELEASE_OPENING and not _wide_open(opened):
                # the robot's own width signal says the pads are still on the part: whatever the valve
                # did, nothing was let go, so the part is still believed held (the next perception and
                # plan start from a part in the hand, not from one in its slot)
                self.events.append(
                    {
                        "event": "fingers stuck",
                        "part": self.believed_held,
                        "width_mm": opened * 1000,
                        "held_mm": holding * 1000,
                    }
                )
                return (
                    f"the fingers did not open: {opened * 1000:.1f} mm after the valve opened on "
                    f"{self.believed_held} held at {holding * 1000:.1f} mm"
                )
            if self.grip is not None:  # believed where the hand let it go until it is next perceived
                self.let_go = (self.believed_held, self.grip[0], self.cell.backend.tcp_pose() @ self.grip[1])
            self.released, self.believed_held, self.grip = self.believed_held, None, None
            return None
        grasp = self.cell.backend.close_gripper()
        if grasp.width < MIN_HELD_WIDTH:
            self.events.append({"event": "grasp miss", "expected": expect, "width_mm": grasp.width * 1000})
            # What a robot does after closing on air: open again and back off straight up, so the next
            # attempt starts as taught (fingers open) and nothing is swept by a low joint move.
            self.cell.backend.open_gripper()
            stuck = self._back_off("retreat from miss", expect)
            return f"grasp missed: the fingers closed to {grasp.width * 1000:.1f} mm with nothing between them{stuck}"
        self.believed_held = expect
        self.last_grasp_pose = self.cell.backend.tcp_pose()
        # where the part sits in the hand, as the robot can know it: its perceived pose before the
        # grasp, seen from the tool as it closed (the world model carries it there)
        part = self.perceived_pose(expect) if expect in BUTTONS or expect in BOARDS else None
        label = next((d.label for d in self.detections if d.name == expect), expect)
        self.grip = None if part is None else (label, P.inverse(self.last_grasp_pose) @ part)
        return None
