"""Object descriptions shared by the cell, perception and the dataset writer (metres, kilograms).

Every object is described parametrically, so the collision shapes the simulator uses, the meshes the
renderer draws and the model points the pose metrics sample all come from the same numbers. The object
frame is the centre of the axis-aligned bounding box, as the BOP format expects of its models.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from domains import pose as P


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder along the object's z axis; `z` is its centre height in the object frame."""

    radius: float
    length: float
    z: float


@dataclass(frozen=True)
class RestingPose:
    """A stable way to lie on a flat surface: object pose in the surface frame (x, y, yaw = 0)."""

    name: str
    pose: np.ndarray = field(compare=False)
    probability: float


@dataclass(frozen=True)
class ButtonSpec:
    """A push-button: a stack of coaxial cylinders, bottom (stem) first, face on top.

    `stem_length` is how deep the body goes into a slot: seated, the part above the stem rests on the
    board's top surface, which fixes the thesis's slot -> button-centre offset `c`.
    """

    name: str
    pddl_type: str
    parts: tuple[Cylinder, ...]
    mass: float
    body_rgba: tuple[float, float, float, float]
    face: str  # design printed on the face: "red", "arrow", "safety", or "plain" (one colour)
    grasp_height: float  # tcp height above the button's bottom for a top-down grasp of the head
    rests: tuple[tuple[str, float], ...] = (("upright", 0.7), ("side", 0.3))  # resting options, probability
    head_sections: int = 0  # > 0: the head is a prism with this many sides (6: a hex head), else round

    @property
    def height(self) -> float:
        return sum(p.length for p in self.parts)

    @property
    def stem(self) -> Cylinder:
        return self.parts[0]

    @property
    def head(self) -> Cylinder:
        return self.parts[-1]

    @property
    def diameter(self) -> float:
        """Largest distance between two points of the model (BOP `diameter`)."""
        r = max(p.radius for p in self.parts)
        return float(np.hypot(2 * r, self.height))

    @property
    def face_centre(self) -> np.ndarray:
        """The thesis's `b`: centre of the face in the button frame."""
        return np.array([0.0, 0.0, self.height / 2])

    @property
    def seated_offset(self) -> np.ndarray:
        """The thesis's `c`: button centre in its slot's frame (slot frame on the board's top surface)."""
        return np.array([0.0, 0.0, self.height / 2 - self.stem.length])

    def seated_pose(self, slot_pose: np.ndarray) -> np.ndarray:
        return slot_pose @ P.make(self.seated_offset)

    @property
    def resting_poses(self) -> tuple[RestingPose, ...]:
        """Upright on its stem, or on its side: resting on the stem's bottom rim and the outermost rim.

        In the (axial, radial) plane the support line runs from the stem's bottom rim to whichever rim
        point makes the steepest tilt; the centre's height is its distance from that line.
        """
        poses = {
            "upright": P.make((0, 0, self.height / 2)),
            "on_head": P.make((0, 0, self.height / 2), np.diag([1.0, -1.0, -1.0])),  # flat head down
        }
        a0, r0 = -self.height / 2, self.stem.radius
        rims = [(c.z + s * c.length / 2, c.radius) for c in self.parts for s in (-1, 1)]
        tilt, (a1, r1) = max((float(np.arctan2(r - r0, a - a0)), (a, r)) for a, r in rims if a > a0 + 1e-9)
        d = np.array([a1 - a0, r1 - r0]) / np.hypot(a1 - a0, r1 - r0)
        height = abs(d[0] * r0 - d[1] * a0)  # distance from the centre to the support line
        c, s = np.cos(np.pi / 2 - tilt), np.sin(np.pi / 2 - tilt)  # the wide (head) end rides higher
        poses["side"] = P.make((0, 0, height), np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]))
        return tuple(RestingPose(name, poses[name], p) for name, p in self.rests)


@dataclass(frozen=True)
class BoardSpec:
    """A modular button board: a block with a row of blind holes along its x axis.

    Holes have a stated radial clearance over the button stem and a 45-degree lead-in chamfer, so
    insertion is judged against real geometry rather than a threshold.
    """

    name: str
    n_slots: int
    size: tuple[float, float, float]
    pitch: float
    hole_radius: float
    hole_depth: float
    chamfer: float
    rgba: tuple[float, float, float, float]
    pddl_type: str = "Board"

    @property
    def slot_names(self) -> tuple[str, ...]:
        return tuple(f"{self.name}_slot{i}" for i in range(1, self.n_slots + 1))

    def slot_offsets(self) -> dict[str, np.ndarray]:
        """Slot frames in the board frame: on the top surface at each hole's centre, z up.

        Slot 1 is at the board's negative x end; `slot_poses` applies the world-frame rule on top.
        """
        out = {}
        for i, name in enumerate(self.slot_names):
            x = (i - (self.n_slots - 1) / 2) * self.pitch
            out[name] = P.make((x, 0.0, self.size[2] / 2))
        return out

    @staticmethod
    def canonical(board_pose: np.ndarray) -> np.ndarray:
        """The board's pose turned by its 180-degree symmetry, if need be, so its x axis points to +x
        of the frame it is given in: the world-frame slot rule (slot 1 at the smaller x), since no
        camera can tell a board's ends apart. It flips at a yaw of 90 degrees, so cell scenes keep
        boards within +-60 degrees of x."""
        if board_pose[0, 0] < 0:
            return board_pose @ P.make(rotation=P.rot_z(np.pi))
        return board_pose

    def slot_poses(self, board_pose: np.ndarray) -> dict[str, np.ndarray]:
        """Slot frames in the frame `board_pose` is given in, numbered by the world-frame rule."""
        pose = self.canonical(board_pose)
        return {name: pose @ off for name, off in self.slot_offsets().items()}

    @property
    def diameter(self) -> float:
        return float(np.linalg.norm(self.size))

    @property
    def resting_poses(self) -> tuple[RestingPose, ...]:
        return (RestingPose("flat", P.make((0, 0, self.size[2] / 2)), 1.0),)


ObjectSpec = ButtonSpec | BoardSpec


@dataclass(frozen=True)
class SeatError:
    """How far a button is from seated in a slot, measured in the slot's frame."""

    axial: float  # m, along the slot axis: positive = above the seat
    lateral: float  # m, off the slot axis
    tilt: float  # rad, between the button's axis and the slot's axis

    def within(self, position: float, tilt: float) -> bool:
        return float(np.hypot(self.axial, self.lateral)) <= position and self.tilt <= tilt

    @property
    def distance(self) -> float:
        return float(np.hypot(self.axial, self.lateral))


def seat_error(button: ButtonSpec, button_pose: np.ndarray, slot_pose: np.ndarray) -> SeatError:
    """Compare a button's pose with its seated pose in a slot; yaw about the axis does not count,
    because the body is rotationally symmetric and fits the hole at any yaw."""
    seated = button.seated_pose(slot_pose)
    d = P.inverse(slot_pose)[:3, :3] @ (button_pose[:3, 3] - seated[:3, 3])
    cos_tilt = float(np.clip(button_pose[:3, 2] @ slot_pose[:3, 2], -1.0, 1.0))
    return SeatError(float(d[2]), float(np.hypot(d[0], d[1])), float(np.arccos(cos_tilt)))
