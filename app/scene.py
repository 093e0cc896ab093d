"""Scene descriptions: what stands where in the cell, from a YAML file or drawn from a seed.

The world frame has its origin at the robot's base on the table top, x away from the robot, z up; the
table top is z = 0. The marker's axes are aligned with the world's, so "slot 1 has the smaller x in the
marker frame" is a rule about world x as well. Board yaw is kept within +-60 degrees of x so that rule
never flips inside a cell scene.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from domains import pose as P
from domains import user_objects
from domains.buttons.catalogue import BOARDS, BUTTONS, CATALOGUE, slot_board
from perception.camera import AZURE_LIKE_DISTORTION, AZURE_KINECT_1280x720, Intrinsics

SCHEMA_VERSION = 1
BOARD_YAW_LIMIT = np.radians(60.0)
BUTTON_REGION = ((0.32, 0.58), (-0.24, 0.24))  # x, y bounds (m) the arm reaches top-down with margin
BOARD_REGION = ((0.36, 0.56), (-0.20, 0.20))
CLUTTER_REGION = ((0.30, 0.60), (-0.27, 0.27))  # the parts' region and a margin, all in the camera's view


class SceneError(ValueError):
    """A scene file that cannot be built; the message names the field and what would be valid."""


@dataclass(frozen=True)
class Placement:
    """Where one catalogue object is: on the table at (x, y, yaw) in a resting pose, or in a slot."""

    name: str
    xy: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0
    resting: str = "upright"
    slot: str | None = None


@dataclass(frozen=True)
class MarkerSpec:
    """A printed ArUco marker (DICT_4X4_50) lying on the table; `size` is its black square's side."""

    id: int = 0
    size: float = 0.06
    xy: tuple[float, float] = (0.27, -0.33)
    yaw: float = 0.0

    def pose(self) -> np.ndarray:
        """World pose of the marker (its frame: centre, x along its top edge, z up), 0.3 mm proud."""
        return P.make((*self.xy, 0.0003), P.rot_z(self.yaw))


# Three more markers around the workspace, outside the regions parts are drawn from: one marker 66 cm
# from the camera gives the table 4.7 mm and 1.2 degrees off (7.7 mm at the workspace centre, measured
# in this cell); the four solved together pin it to a fraction of that (tests/test_markers.py).
DEFAULT_EXTRA_MARKERS = (
    MarkerSpec(id=1, xy=(0.27, 0.33)),
    MarkerSpec(id=2, xy=(0.58, -0.31)),
    MarkerSpec(id=3, xy=(0.58, 0.31)),
)


@dataclass(frozen=True)
class CameraSpec:
    eye: tuple[float, float, float] = (0.72, -0.02, 0.37)
    target: tuple[float, float, float] = (0.42, -0.02, 0.0)
    intrinsics: Intrinsics = AZURE_KINECT_1280x720
    noise_sigma: float = 0.0  # grey levels (0-255) of additive Gaussian sensor noise
    blur_sigma: float = 0.0  # pixels of Gaussian blur (defocus / motion)


@dataclass(frozen=True)
class LookSpec:
    """How the cell looks, not how it behaves: the table's surface and the light. The default is the cell
    as built; `app.environments.environment(k)` gives other rooms, for datasets whose backgrounds come
    from several."""

    table_rgb: tuple[float, float, float] = (0.62, 0.5, 0.38)
    grain: float = 0.0  # 0: a plain top; up to 1: a printed wood-grain and speckle texture that strong
    texture_seed: int = 0
    light_direction: tuple[float, float, float] = (0.4, -0.3, 1.0)


@dataclass(frozen=True)
class SceneSpec:
    seed: int | None
    placements: tuple[Placement, ...]
    marker: MarkerSpec = field(default_factory=MarkerSpec)
    camera: CameraSpec = field(default_factory=CameraSpec)
    table_size: tuple[float, float, float] = (1.2, 1.0, 0.05)
    table_centre: tuple[float, float] = (0.4, 0.0)
    extra_markers: tuple[MarkerSpec, ...] = ()  # more markers on the table, for a better table pose
    look: LookSpec = field(default_factory=LookSpec)
    # things on the table the task was not told about (user objects, e.g. look-alikes of the parts):
    # built, rendered and collided with like any body, but not in `object_names`, so no perception is
    # given them as inventory and no goal can name them
    clutter: tuple[Placement, ...] = ()

    def placement(self, name: str) -> Placement:
        for p in self.placements:
            if p.name == name:
                return p
        raise KeyError(f"{name!r} is not in the scene; objects: {', '.join(p.name for p in self.placements)}")

    @property
    def object_names(self) -> list[str]:
        return [p.name for p in self.placements]

    def to_dict(self) -> dict[str, Any]:
        cam = asdict(self.camera)
        cam["intrinsics"] = asdict(self.camera.intrinsics)
        objects = {}
        for p in self.placements:
            if p.slot is not None:
                objects[p.name] = {"slot": p.slot}
            else:
                objects[p.name] = _on_table(p)
        return {
            "version": SCHEMA_VERSION,
            "seed": self.seed,
            "table": {"size": list(self.table_size), "centre": list(self.table_centre)},
            "marker": asdict(self.marker),
            "extra_markers": [asdict(m) for m in self.extra_markers],
            "camera": cam,
            **({"look": asdict(self.look)} if self.look != LookSpec() else {}),
            "objects": objects,
            **({"clutter": {c.name: _on_table(c) for c in self.clutter}} if self.clutter else {}),
        }

    def to_yaml(self) -> str:
        def clean(v):
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, list | tuple):
                return [clean(x) for x in v]
            if isinstance(v, np.floating | float):
                return round(float(v), 6)
            return v

        return yaml.safe_dump(clean(self.to_dict()), sort_keys=False)


def _on_table(p: Placement) -> dict[str, Any]:
    """A placement on the table as a scene file writes it."""
    return {"xy": list(p.xy), "yaw": float(p.yaw), "resting": p.resting}


def _footprint(name: str) -> float:
    """Radius of the table area an object claims, including room for the open gripper's fingers."""
    if name in BOARDS:
        sx, sy, _ = BOARDS[name].size
        return float(np.hypot(sx, sy) / 2)
    if name in BUTTONS:
        return BUTTONS[name].head.radius + 0.025
    extent = user_objects.load(name).mesh().extents  # clutter is never grasped: no room for fingers
    return float(np.hypot(extent[0], extent[1]) / 2)


def _user_object(name: str, where: str) -> user_objects.MeshSpec:
    spec = user_objects.load(name)
    if not isinstance(spec, user_objects.MeshSpec):
        added = ", ".join(user_objects.all_objects())
        raise SceneError(
            f"{where}: {name!r} is not a user object; clutter is made of your own objects"
            + (f" ({added})" if added else "; add one with `teachcell objects add`")
        )
    return spec


def random_scene(
    seed: int,
    allow_side: bool = True,
    slot_probability: float = 0.3,
    side_probability: float = 0.15,
    max_attempts: int = 200,
    clutter: tuple[str, ...] = (),
) -> SceneSpec:
    """Boards and buttons at plausible, non-overlapping poses drawn from `seed`.

    Buttons stand upright, lie on their side (if allowed) or sit in a free slot. Overlaps are resampled;
    running out of attempts is an error rather than a silently crowded scene. `clutter` (user objects)
    is drawn last, each in its most likely resting pose, among the parts and a little around them, so
    the parts of a seed's scene are the same with or without it.
    """
    rng = np.random.default_rng(seed)
    marker = MarkerSpec()
    taken: list[tuple[np.ndarray, float]] = [(np.array(marker.xy), marker.size * 0.75 + 0.01)]
    placements: list[Placement] = []

    def draw(name: str, region, attempts: int = max_attempts) -> tuple[float, float]:
        r = _footprint(name)
        for _ in range(attempts):
            xy = np.array([rng.uniform(*region[0]), rng.uniform(*region[1])])
            if all(np.linalg.norm(xy - c) > r + rc + 0.01 for c, rc in taken):
                taken.append((xy, r))
                return float(xy[0]), float(xy[1])
        raise SceneError(f"seed {seed}: could not place {name} without overlap in {attempts} attempts")

    for name in BOARDS:
        x, y = draw(name, BOARD_REGION)
        placements.append(Placement(name, (x, y), float(rng.uniform(-BOARD_YAW_LIMIT, BOARD_YAW_LIMIT)), "flat"))
    free_slots = [s for b in BOARDS.values() for s in b.slot_names]
    for name in BUTTONS:
        u = rng.random()
        if u < slot_probability and free_slots:
            slot = free_slots.pop(int(rng.integers(len(free_slots))))
            placements.append(Placement(name, slot=slot))
            continue
        resting = "side" if allow_side and u < slot_probability + side_probability else "upright"
        x, y = draw(name, BUTTON_REGION)
        placements.append(Placement(name, (x, y), float(rng.uniform(-np.pi, np.pi)), resting))
    extras = []
    taken += [(np.array(m.xy), m.size * 0.75 + 0.01) for m in DEFAULT_EXTRA_MARKERS]  # never hide a marker
    for name in clutter:
        spec = _user_object(name, f"seed {seed}: clutter")
        rest = max(spec.resting_poses, key=lambda r: r.probability).name
        x, y = draw(name, CLUTTER_REGION, 10 * max_attempts)  # the gaps left between the parts are few
        extras.append(Placement(name, (x, y), float(rng.uniform(-np.pi, np.pi)), rest))
    return SceneSpec(
        seed=seed,
        placements=tuple(placements),
        marker=marker,
        extra_markers=DEFAULT_EXTRA_MARKERS,
        clutter=tuple(extras),
    )


def cell_region() -> tuple[tuple[float, float], tuple[float, float]]:
    """The cell's workspace (where random scenes put boards and buttons) in the table marker's frame:
    ((x0, x1), (y0, y1)) in m. Datasets of the cell place or frame their parts in it."""
    mx, my = MarkerSpec().xy
    (x0, x1), (y0, y1) = (
        (min(BUTTON_REGION[i][0], BOARD_REGION[i][0]), max(BUTTON_REGION[i][1], BOARD_REGION[i][1])) for i in (0, 1)
    )
    return (x0 - mx, x1 - mx), (y0 - my, y1 - my)


def with_sensor(
    spec: SceneSpec, noise_sigma: float = 2.0, blur_sigma: float = 0.6, distortion=AZURE_LIKE_DISTORTION
) -> SceneSpec:
    """`spec` seen by a camera with a real sensor's faults: grey-level noise, a little defocus and a
    distorting lens. The held-out cell renders that judge perception use it, so nothing is scored on
    images cleaner than a real camera gives."""
    k = replace(spec.camera.intrinsics, distortion=tuple(float(c) for c in distortion))
    camera = replace(spec.camera, intrinsics=k, noise_sigma=noise_sigma, blur_sigma=blur_sigma)
    return replace(spec, camera=camera)


def _require(mapping: Any, key: str, where: str, kinds: type | tuple[type, ...], default: Any = ...) -> Any:
    if not isinstance(mapping, dict):
        raise SceneError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    if key not in mapping:
        if default is ...:
            raise SceneError(f"{where}.{key}: missing (required)")
        return default
    value = mapping[key]
    if not isinstance(value, kinds) or isinstance(value, bool):
        names = kinds.__name__ if isinstance(kinds, type) else " or ".join(k.__name__ for k in kinds)
        raise SceneError(f"{where}.{key}: expected {names}, got {value!r}")
    return value


def _vector(mapping: dict, key: str, where: str, n: int, default: Any = ...) -> tuple[float, ...]:
    value = _require(mapping, key, where, (list, tuple), default)
    if value is default:
        return tuple(default)
    if len(value) != n or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        raise SceneError(f"{where}.{key}: expected a list of {n} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _resting(spec: dict, where: str, name: str, poses) -> str:
    """The `resting` field of a placement on the table: one of the object's resting poses, its first by
    default; anything else is a one-line error naming the valid ones."""
    valid = [r.name for r in poses]
    resting = _require(spec, "resting", where, str, valid[0])
    if resting not in valid:
        raise SceneError(f"{where}.resting: {resting!r} is not a resting pose of {name}; valid: {', '.join(valid)}")
    return resting


def parse_scene(data: Any, source: str = "scene") -> SceneSpec:
    """Validate a scene mapping; every error names the offending field and the valid choices."""
    if not isinstance(data, dict):
        raise SceneError(f"{source}: expected a mapping with 'objects', got {type(data).__name__}")
    version = data.get("version", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise SceneError(f"{source}.version: unsupported scene version {version!r}; this build reads {SCHEMA_VERSION}")
    known_top = {"version", "seed", "table", "marker", "extra_markers", "camera", "look", "objects", "clutter"}
    for key in data:
        if key not in known_top:
            raise SceneError(f"{source}: unknown key {key!r}; valid keys: {', '.join(sorted(known_top))}")
    seed = data.get("seed")
    table = data.get("table", {})
    table_size = _vector(table, "size", f"{source}.table", 3, (1.2, 1.0, 0.05))
    table_centre = _vector(table, "centre", f"{source}.table", 2, (0.4, 0.0))
    m = data.get("marker", {})
    marker = MarkerSpec(
        id=int(_require(m, "id", f"{source}.marker", int, 0)),
        size=float(_require(m, "size", f"{source}.marker", (int, float), 0.06)),
        xy=_vector(m, "xy", f"{source}.marker", 2, MarkerSpec().xy),
        yaw=float(_require(m, "yaw", f"{source}.marker", (int, float), 0.0)),
    )
    if not 0 <= marker.id < 50:
        raise SceneError(f"{source}.marker.id: {marker.id} is outside DICT_4X4_50 (valid: 0..49)")
    extra = []
    listed = _require(data, "extra_markers", source, list, [])
    for i, e in enumerate(listed):
        where = f"{source}.extra_markers[{i}]"
        spec = MarkerSpec(
            id=int(_require(e, "id", where, int)),
            size=float(_require(e, "size", where, (int, float), 0.06)),
            xy=_vector(e, "xy", where, 2),
            yaw=float(_require(e, "yaw", where, (int, float), 0.0)),
        )
        if not 0 <= spec.id < 50:
            raise SceneError(f"{where}.id: {spec.id} is outside DICT_4X4_50 (valid: 0..49)")
        if spec.id in [marker.id, *(m.id for m in extra)]:
            raise SceneError(f"{where}.id: marker id {spec.id} is used twice; each marker needs its own id")
        extra.append(spec)
    c = data.get("camera", {})
    default_cam = CameraSpec()
    intr = c.get("intrinsics", asdict(default_cam.intrinsics)) if isinstance(c, dict) else None
    try:
        intrinsics = Intrinsics(**{**intr, "distortion": tuple(intr.get("distortion", (0.0,) * 5))})
    except (TypeError, AttributeError) as exc:
        raise SceneError(
            f"{source}.camera.intrinsics: {exc}; expected width, height, fx, fy, cx, cy[, distortion]"
        ) from None
    camera = CameraSpec(
        eye=_vector(c, "eye", f"{source}.camera", 3, default_cam.eye),
        target=_vector(c, "target", f"{source}.camera", 3, default_cam.target),
        intrinsics=intrinsics,
        noise_sigma=float(_require(c, "noise_sigma", f"{source}.camera", (int, float), 0.0)),
        blur_sigma=float(_require(c, "blur_sigma", f"{source}.camera", (int, float), 0.0)),
    )
    objects = _require(data, "objects", source, dict)
    placements = []
    used_slots: dict[str, str] = {}
    for name, spec in objects.items():
        where = f"{source}.objects.{name}"
        if name not in CATALOGUE and not isinstance(user_objects.load(name), user_objects.MeshSpec):
            added = ", ".join(user_objects.all_objects())
            raise SceneError(
                f"{where}: unknown object; catalogue: {', '.join(CATALOGUE)}"
                + (f"; your objects: {added}" if added else "; add your own with `teachcell objects add`")
            )
        if not isinstance(spec, dict):
            raise SceneError(f"{where}: expected a mapping with xy/yaw/resting or slot, got {spec!r}")
        if "slot" in spec:
            slot = _require(spec, "slot", where, str)
            if name not in BUTTONS:
                raise SceneError(f"{where}.slot: only buttons go into slots ({', '.join(BUTTONS)})")
            all_slots = [s for b in BOARDS.values() for s in b.slot_names]
            if slot not in all_slots:
                raise SceneError(f"{where}.slot: unknown slot {slot!r}; known slots: {', '.join(all_slots)}")
            if slot in used_slots:
                raise SceneError(f"{where}.slot: {slot} already holds {used_slots[slot]}")
            board = slot_board(slot).name
            if board not in objects:
                raise SceneError(f"{where}.slot: {slot} is on {board}, which is not in the scene")
            used_slots[slot] = name
            placements.append(Placement(name, slot=slot))
            continue
        xy = _vector(spec, "xy", where, 2)
        yaw = float(_require(spec, "yaw", where, (int, float), 0.0))
        resting = _resting(spec, where, name, (CATALOGUE.get(name) or user_objects.load(name)).resting_poses)
        if name in BOARDS and abs(yaw) > BOARD_YAW_LIMIT + 1e-9:
            raise SceneError(
                f"{where}.yaw: {np.degrees(yaw):.1f} deg is beyond +-60 deg of the marker's x axis, where slot "
                "numbering would flip"
            )
        placements.append(Placement(name, xy, yaw, resting))
    lk = data.get("look", {})
    look = LookSpec(
        _vector(lk, "table_rgb", f"{source}.look", 3, LookSpec.table_rgb),
        float(_require(lk, "grain", f"{source}.look", (int, float), 0.0)),
        int(_require(lk, "texture_seed", f"{source}.look", int, 0)),
        _vector(lk, "light_direction", f"{source}.look", 3, LookSpec.light_direction),
    )
    clutter = []
    for name, spec in _require(data, "clutter", source, dict, {}).items():
        where = f"{source}.clutter.{name}"
        if name in objects:
            raise SceneError(f"{where}: {name} is already under objects; an object is a part or clutter, not both")
        resting = _resting(spec, where, name, _user_object(name, where).resting_poses)
        yaw = float(_require(spec, "yaw", where, (int, float), 0.0))
        clutter.append(Placement(name, _vector(spec, "xy", where, 2), yaw, resting))
    return SceneSpec(
        seed, tuple(placements), marker, camera, table_size, table_centre, tuple(extra), look, tuple(clutter)
    )


def read_yaml(path: str | Path, what: str, error: type[ValueError]) -> Any:
    """A YAML file's content; a missing or malformed file raises `error` in one line with the place."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise error(f"{path}: not valid YAML{at}: {getattr(exc, 'problem', exc)}") from None


def load_scene(path: str | Path) -> SceneSpec:
    return parse_scene(read_yaml(path, "scene", SceneError), str(path))
