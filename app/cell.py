"""The simulated work cell: table, marker, A0509 with gripper, boards, buttons and a fixed camera.

Every pybullet call names this cell's client, so several cells can live in one process (tests,
parallel benchmark workers) and nothing depends on an implicit default connection. Physics runs at
240 Hz; boards are static concave meshes (pybullet only keeps a mesh's holes on static bodies), buttons
are dynamic bodies built from the same cylinders as their catalogue geometry.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as pb

from app.scene import SceneSpec
from domains import pose as P
from domains import user_objects
from domains.buttons.catalogue import BOARDS, BUTTONS, slot_board
from domains.meshes import board_visual_files, button_files, marker_files, surface_files
from perception import lens
from perception.camera import gl_view, look_at
from perception.camera_backend import CameraFrame
from skills.arm import Arm
from skills.backend import PybulletRobot, RecordRobot
from skills.gripper import Gripper
from skills.ik import Kinematics
from skills.motion import Motion
from skills.robot_model import URDF_PATH
from skills.shapes import camera_housing, collision_shape
from skills.trajectory import CONTROL_DT
from skills.world_model import WorldModel

HOME_Q = np.array([0.0, -0.25, 2.2, 0.0, 1.2, 0.0])  # tucked over the base, clear of the camera's view
PERCEIVE_Q = HOME_Q  # `perceive_pose`: no robot pixel over the workspace (tests/test_perceive_pose.py)
SETTLE_SECONDS = 0.6
BUTTON_FRICTION = 0.8
CONTACT_BREAKING = 0.002  # m: a contact point that drifts this far is dropped (see _build)
CLAMP_EVERY = 4  # physics steps between looks at the shut gripper's pads (Gripper.clamp): 60 Hz


def marker_calibration_error(mm: float, deg: float, seed: int = 0) -> np.ndarray:
    """A table marker's calibration `mm` and `deg` off, in the table's plane (for `Cell.calibration_error`):
    a direction and a sense of turn drawn from `seed`. The marker lies on the table the robot stands on,
    so its height and tilt are mechanical facts; what a calibration of it gets wrong is where on the
    table it lies and which way it faces (a 0.5 degree heading error moves a part 30 cm from the marker
    2.6 mm). A tilt would lift parts far from the marker off the table plane the state reads them on."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(0.0, 2 * np.pi)
    shift = mm / 1000.0 * np.array([np.cos(heading), np.sin(heading), 0.0])
    return P.make(shift, P.rot_z(np.radians(deg) * rng.choice([-1.0, 1.0])))


@dataclass(frozen=True)
class Frame:
    """One camera frame: what a real camera delivers (image and calibration), plus the time it was taken."""

    rgb: np.ndarray  # (H, W, 3) uint8
    intrinsics: object
    camera_pose: np.ndarray  # world pose of the camera (known from the cell's calibration)
    time: float
    segmentation: np.ndarray | None = None  # body id per pixel; simulator-only, for labels and tests


class Cell:
    """A built scene. `Cell(scene)` connects and builds; `close()` disconnects."""

    def __init__(self, scene: SceneSpec, gui: bool = False, kinematics: Kinematics | None = None):
        self.scene = scene
        self.gui = gui
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        self.sim_time = 0.0
        self._steps = 0
        # The marker's pose as the cell's calibration states it is this error (in the marker's frame) off
        # where the marker lies: a real cell measures its table marker against the robot's base (touched
        # with the tool, say) to a millimetre or so. What the robot is told goes through it
        # (`calibrated_marker_pose`); the scene and its judge keep the truth. Identity unless a study sets it.
        self.calibration_error = np.eye(4)
        self.watchers: list = []  # called after every physics step (an episode recorder's viewer camera)
        try:
            self._build(kinematics or Kinematics())
        except Exception:
            pb.disconnect(self.client)
            raise

    # -- construction -------------------------------------------------------------------------
    def _build(self, kinematics: Kinematics) -> None:
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        # Contact points are dropped once they drift 2 mm (Bullet's default: 20 mm). A pair's manifold
        # holds four points and keeps the deepest, each with the normal it was made with, so a point
        # made with a pad's normal on its far side stayed while the opening pad drove its penetration
        # deeper, pushing a seated safety button after the pad and out of its hole (bench/solve three
        # seed 42, insert_one seed 67 on posenet; bulletphysics/bullet3 issue 1739; tests/test_release.py).
        pb.setPhysicsEngineParameter(
            fixedTimeStep=CONTROL_DT,
            numSolverIterations=100,
            contactBreakingThreshold=CONTACT_BREAKING,
            physicsClientId=c,
        )
        if self.gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=c)
        sx, sy, sz = self.scene.table_size
        cx, cy = self.scene.table_centre
        table_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2], physicsClientId=c)
        look = self.scene.look
        table_vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2], rgbaColor=[*look.table_rgb, 1], physicsClientId=c
        )
        self.table = pb.createMultiBody(0, table_col, table_vis, [cx, cy, -sz / 2], physicsClientId=c)
        pb.changeDynamics(self.table, -1, lateralFriction=0.6, physicsClientId=c)
        if look.grain > 0:  # a printed top, drawn just under the markers (they are 0.3 mm proud)
            obj, png = surface_files(look.table_rgb, look.grain, look.texture_seed, (sx, sy))
            vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj), rgbaColor=[1, 1, 1, 1], physicsClientId=c)
            top = pb.createMultiBody(0, -1, vis, [cx, cy, 0.0001], physicsClientId=c)
            pb.changeVisualShape(
                top, -1, textureUniqueId=pb.loadTexture(str(png), physicsClientId=c), physicsClientId=c
            )
        self.marker = self._add_marker(self.scene.marker)
        self.extra_markers = [self._add_marker(m) for m in self.scene.extra_markers]
        self.robot = pb.loadURDF(
            str(URDF_PATH), [0, 0, 0], useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c
        )
        self.kin = kinematics
        self.arm = Arm(c, self.robot, kinematics, self.step)
        self.gripper = Gripper(c, self.robot, self.step, ignore=(self.table,))
        self.backend = PybulletRobot(self.arm, self.gripper)
        self.motion = Motion(self.backend, kinematics, seed=self.scene.seed or 0)
        self.arm.reset(HOME_Q)
        self.gripper.reset_open()
        self.bodies: dict[str, int] = {}
        board_poses = {}
        for p in self.scene.placements:
            if p.name in BOARDS:
                pose = P.make((*p.xy, 0.0), P.rot_z(p.yaw)) @ BOARDS[p.name].resting_poses[0].pose
                board_poses[p.name] = pose
                self.bodies[p.name] = self._add_board(p.name, pose)
        for p in self.scene.placements:
            if p.name not in BUTTONS:
                continue
            spec = BUTTONS[p.name]
            if p.slot is not None:
                board = slot_board(p.slot)
                pose = spec.seated_pose(board.slot_poses(board_poses[board.name])[p.slot])
                pose = P.make((0, 0, 0.0005)) @ pose
            else:
                rest = {r.name: r.pose for r in spec.resting_poses}[p.resting]
                pose = P.make((*p.xy, 0.001), P.rot_z(p.yaw)) @ rest
            self.bodies[p.name] = self._add_button(p.name, pose)
        # user objects, the scene's parts and its clutter alike: clutter is a body like any other (truth,
        # collisions, the judge's name_of), only not in the inventory
        for p in (*self.scene.placements, *self.scene.clutter):
            part = user_objects.load(p.name) if p.name not in BOARDS and p.name not in BUTTONS else None
            if part is not None:
                rest = {r.name: r.pose for r in part.resting_poses}[p.resting]
                self.bodies[p.name] = self._add_part(part, P.make((*p.xy, 0.001), P.rot_z(p.yaw)) @ rest)
        for _ in range(int(SETTLE_SECONDS / CONTROL_DT)):
            self.step()
        self.camera_pose = look_at(self.scene.camera.eye, self.scene.camera.target)
        self.camera_body = camera_housing(c, self.camera_pose)
        # what the robot plans against: the fixed cell from its calibration, the rest as perceived
        self.model = WorldModel(kinematics, self.scene.table_size, self.scene.table_centre, self.camera_pose)

    def _add_marker(self, m) -> int:
        obj, png, _ = marker_files(m.id, m.size)
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj), rgbaColor=[1, 1, 1, 1], physicsClientId=self.client)
        pos, quat = P.to_xyz_quat(m.pose())
        body = pb.createMultiBody(0, -1, vis, pos, quat, physicsClientId=self.client)
        tex = pb.loadTexture(str(png), physicsClientId=self.client)
        pb.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=self.client)
        return body

    def _add_board(self, name: str, pose: np.ndarray) -> int:
        spec = BOARDS[name]
        col = collision_shape(self.client, name)
        vis = pb.createVisualShape(
            pb.GEOM_MESH, fileName=str(board_visual_files(spec)), rgbaColor=list(spec.rgba), physicsClientId=self.client
        )
        pos, quat = P.to_xyz_quat(pose)
        body = pb.createMultiBody(0, col, vis, pos, quat, physicsClientId=self.client)
        pb.changeDynamics(body, -1, lateralFriction=0.4, physicsClientId=self.client)
        return body

    def _add_button(self, name: str, pose: np.ndarray) -> int:
        spec = BUTTONS[name]
        col = collision_shape(self.client, name)
        obj, png = button_files(spec)
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj), rgbaColor=[1, 1, 1, 1], physicsClientId=self.client)
        pos, quat = P.to_xyz_quat(pose)
        body = pb.createMultiBody(spec.mass, col, vis, pos, quat, physicsClientId=self.client)
        tex = pb.loadTexture(str(png), physicsClientId=self.client)
        pb.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=self.client)
        pb.changeDynamics(
            body,
            -1,
            lateralFriction=BUTTON_FRICTION,
            rollingFriction=1e-4,
            spinningFriction=1e-4,
            physicsClientId=self.client,
        )
        return body

    def _add_part(self, spec, pose: np.ndarray) -> int:
        """A user's own object: a dynamic body whose collision shape is its mesh's convex hull (what
        pybullet gives any dynamic mesh), drawn with the mesh itself."""
        col = collision_shape(self.client, spec.name)
        vis = pb.createVisualShape(
            pb.GEOM_MESH, fileName=spec.mesh_file, rgbaColor=list(spec.rgba), physicsClientId=self.client
        )
        pos, quat = P.to_xyz_quat(pose)
        body = pb.createMultiBody(spec.mass, col, vis, pos, quat, physicsClientId=self.client)
        if spec.texture:
            tex = pb.loadTexture(spec.texture, physicsClientId=self.client)
            pb.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=self.client)
        pb.changeDynamics(body, -1, lateralFriction=BUTTON_FRICTION, physicsClientId=self.client)
        return body

    # -- running ------------------------------------------------------------------------------
    def step(self) -> None:
        pb.stepSimulation(physicsClientId=self.client)
        self.sim_time += CONTROL_DT
        self._steps += 1
        if self._steps % CLAMP_EVERY == 0:
            self.gripper.clamp()  # acts only while the valve is shut and nothing is held
        for watcher in self.watchers:
            watcher(self)
        if self.gui:
            time.sleep(CONTROL_DT)

    def record_robot(self, out) -> RecordRobot:
        """From now on, every command to the robot is also written to `out` (see RecordRobot)."""
        self.backend = RecordRobot(self.backend, out)
        self.motion.robot = self.backend
        return self.backend

    def wait(self, seconds: float) -> None:
        for _ in range(int(round(seconds / CONTROL_DT))):
            self.step()

    def close(self) -> None:
        if getattr(self, "model", None) is not None:
            self.model.close()
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    def __enter__(self) -> Cell:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- simulator truth (the oracle and the success judge use these; learned perception never does) --
    def pose(self, name: str) -> np.ndarray:
        if name not in self.bodies:
            raise KeyError(f"{name!r} is not in this cell; objects: {', '.join(self.bodies)}")
        pos, quat = pb.getBasePositionAndOrientation(self.bodies[name], physicsClientId=self.client)
        return P.from_xyz_quat(pos, quat)

    def slot_pose(self, slot: str) -> np.ndarray:
        board = slot_board(slot)
        return board.slot_poses(self.pose(board.name))[slot]

    def name_of(self, body: int | None) -> str | None:
        for name, b in self.bodies.items():
            if b == body:
                return name
        return None

    def marker_pose(self) -> np.ndarray:
        return self.scene.marker.pose()

    def marker_layout(self) -> tuple[tuple[int, float, np.ndarray], ...]:
        """(id, black side, world pose) of every marker the scene file declares, the table's first."""
        return tuple((m.id, m.size, m.pose()) for m in (self.scene.marker, *self.scene.extra_markers))

    def calibrated_marker_pose(self) -> np.ndarray:
        """The table marker's pose as the robot is told it: the truth through `calibration_error`."""
        return self.marker_pose() @ self.calibration_error

    def calibrated_marker_layout(self) -> tuple[tuple[int, float, np.ndarray], ...]:
        """`marker_layout` as the robot is told it: the markers lie on one table, measured from its
        marker, so the calibration's error moves them all with it."""
        moved = self.calibrated_marker_pose() @ np.linalg.inv(self.marker_pose())
        return tuple((i, size, moved @ pose) for i, size, pose in self.marker_layout())

    # -- the camera -----------------------------------------------------------------------------
    def render(
        self, intrinsics=None, camera_pose=None, segmentation: bool = False, rng: np.random.Generator | None = None
    ) -> Frame:
        """A frame from the cell camera (or another pose/intrinsics), with the scene's sensor effects."""
        cam = self.scene.camera
        k = intrinsics or cam.intrinsics
        pose = self.camera_pose if camera_pose is None else camera_pose
        flags = 0 if segmentation else pb.ER_NO_SEGMENTATION_MASK
        # a distorting lens: a wider pinhole canvas is drawn, then sampled through the lens
        drawn = lens.distort_maps(k)[0] if lens.distorts(k) else k
        _, _, rgba, _, seg = pb.getCameraImage(
            drawn.width,
            drawn.height,
            viewMatrix=gl_view(pose),
            projectionMatrix=drawn.gl_projection(),
            renderer=pb.ER_TINY_RENDERER,
            lightDirection=list(self.scene.look.light_direction),
            shadow=0,
            flags=flags,
            physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, np.uint8).reshape(drawn.height, drawn.width, 4)[:, :, :3].copy()
        seg_arr = np.asarray(seg, np.int32).reshape(drawn.height, drawn.width) if segmentation else None
        if drawn is not k:
            rgb = lens.distort(rgb, k)
            seg_arr = None if seg_arr is None else lens.distort(seg_arr, k, nearest=True)
        if cam.blur_sigma > 0:
            rgb = cv2.GaussianBlur(rgb, (0, 0), cam.blur_sigma)
        if cam.noise_sigma > 0:
            rng = rng or np.random.default_rng(int(self.sim_time * 1000) + (self.scene.seed or 0))
            noisy = rgb.astype(np.float32) + rng.normal(0, cam.noise_sigma, rgb.shape)
            rgb = np.clip(noisy, 0, 255).astype(np.uint8)
        return Frame(rgb, k, pose, self.sim_time, seg_arr)

    def camera(self) -> CellCamera:
        """The cell camera as a CameraBackend."""
        return CellCamera(self)

    def held_object(self) -> str | None:
        return self.name_of(self.gripper.held)


class CellCamera:
    """The simulated camera behind the CameraBackend methods: the image a real camera would give, its
    calibration, and the time it was taken; no segmentation, no poses."""

    name = "pybullet"

    def __init__(self, cell: Cell):
        self.cell = cell
        self.intrinsics = cell.scene.camera.intrinsics
        self.distortion = np.asarray(self.intrinsics.distortion, float)  # the scene file's lens

    def frame(self) -> CameraFrame:
        f = self.cell.render()
        return CameraFrame(f.rgb, self.intrinsics, self.distortion, f.time)
