"""Any photo: one image from any calibrated camera -> detections, BOP19 rows, predicates, an overlay.

The photo is undistorted and resampled in one remap to the pinhole intrinsics the network was
trained with (the checkpoint's camera, else the cell's Azure Kinect), the marker found in the
result gives the table, and posenet with the support prior does the rest. Poses are reported in the
camera frame and in the table (marker) frame; the predicates come from the shared scene manager with
the object set as the inventory.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from perception.camera import AZURE_KINECT_1280x720, Intrinsics
from perception.dataset import OBJECT_SETS
from perception.lens import undistort


class PhotoError(ValueError):
    pass


@dataclass
class PhotoResult:
    detections: list  # perception.plugin.Detection, poses in the table frame
    camera_detections: list  # perception.posenet.predict.PoseDetection, camera frame (resampled image)
    predicates: list[str]
    marker_camera: np.ndarray
    image: np.ndarray  # the resampled, undistorted RGB the network saw
    intrinsics: Intrinsics


def resample(image: np.ndarray, photo: Intrinsics, target: Intrinsics) -> np.ndarray:
    """Undistort `image` (taken with `photo`) and resample it to the distortion-free `target` camera."""
    if image.shape[:2] != (photo.height, photo.width):
        raise PhotoError(
            f"photo is {image.shape[1]}x{image.shape[0]} but the calibration is for {photo.width}x{photo.height}"
        )
    return undistort(image, photo, target)


def trained_intrinsics(config: dict) -> Intrinsics:
    cam = config.get("camera")
    if not cam:
        return AZURE_KINECT_1280x720
    return Intrinsics(int(cam["width"]), int(cam["height"]), cam["fx"], cam["fy"], cam["cx"], cam["cy"])


def perceive_photos(
    images: Sequence[np.ndarray],
    calibration: Intrinsics,
    objects: str = "buttons",
    checkpoint: Path | None = None,
    marker_id: int = 0,
    marker_size: float = 0.06,
    workspace: tuple | None = None,
    names: Sequence[str] | None = None,
) -> Iterator[PhotoResult]:
    """Photos of one camera, in order, perceived as a stream: one network loaded for all of them, and
    the next photo's network run while this one's detections are put on the table
    (`PosenetPerception.stream`). Every photo is resampled and its marker found before any is
    perceived, so a photo without a marker is refused (named by `names`) before any work is done.
    `workspace`: ((x0, x1), (y0, y1)) m in the marker frame where parts may lie (the network's crop);
    None: the region its training images placed them in."""
    from perception.aruco import MarkerNotFoundError, detect
    from perception.plugin import Observation
    from perception.posenet.plugin import PosenetPerception
    from perception.scene import SceneManager

    if objects not in OBJECT_SETS:
        raise PhotoError(f"unknown object set {objects!r}; available: {', '.join(OBJECT_SETS)}")
    plugin = PosenetPerception(checkpoint, marker_id=marker_id, marker_size=marker_size)
    target = trained_intrinsics(plugin.predictor.config)
    inventory = tuple(OBJECT_SETS[objects])
    names = list(names) if names is not None else [""] * len(images)
    seen = []
    for name, image in zip(names, images, strict=True):
        which = f"{name}: " if name else ""
        try:
            rgb = resample(image, calibration, target)
            T_cam_table = detect(rgb, target.K, target.distortion, marker_id, marker_size).camera_to_marker
        except MarkerNotFoundError as exc:
            raise PhotoError(f"{which}no table in the photo: {exc} (the marker must be visible)") from exc
        except PhotoError as exc:
            raise PhotoError(f"{which}{exc}") from exc
        # the table (marker) frame is the world here: the marker sits at its origin, the camera where it says
        obs = Observation(
            inventory=inventory,
            image=rgb,
            intrinsics=target,
            camera_pose=np.linalg.inv(T_cam_table),
            marker_pose=np.eye(4),
            workspace=workspace,
        )
        seen.append((obs, T_cam_table))
    manager = SceneManager(inventory) if objects == "buttons" else None
    for (obs, T_cam_table), dets in zip(seen, plugin.stream(o for o, _ in seen), strict=True):
        state = manager.state(dets) if manager is not None else frozenset()
        yield PhotoResult(dets, plugin.last["raw"], sorted(str(a) for a in state), T_cam_table, obs.image, target)


def write_outputs(result: PhotoResult, out: Path, image_name: str = "photo") -> dict[str, Path]:
    from perception import bop
    from perception.posenet.geometry import project
    from perception.posenet.predict import PoseDetection, draw_detections, model_sizes

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    T_cam_table = result.marker_camera
    dets = [
        {
            "label": d.label,
            "name": d.name,
            "score": d.score,
            "pose_table": d.pose.tolist(),
            "pose_camera": (T_cam_table @ d.pose).tolist(),
            "position_table_mm": (d.pose[:3, 3] * 1000).round(2).tolist(),
        }
        for d in result.detections
    ]
    paths = {
        "detections": out / "detections.json",
        "csv": out / "results.csv",
        "predicates": out / "predicates.json",
        "overlay": out / "overlay.png",
    }
    bop.atomic_write_json(
        paths["detections"],
        {
            "image": image_name,
            "camera_to_table": T_cam_table.tolist(),
            "intrinsics": result.intrinsics.K.tolist(),
            "detections": dets,
        },
    )
    rows = ["scene_id,im_id,obj_id,score,R,t,time"]
    for d in result.detections:
        T = T_cam_table @ d.pose
        rows.append(
            f"0,0,{bop.obj_id(d.label)},{d.score:.4f},{' '.join(f'{v:.6f}' for v in T[:3, :3].ravel())},"
            f"{' '.join(f'{v:.3f}' for v in T[:3, 3] * 1000)},-1"
        )
    bop.atomic_write_bytes(paths["csv"], ("\n".join(rows) + "\n").encode())
    bop.atomic_write_json(paths["predicates"], {"predicates": result.predicates})
    shown = [
        PoseDetection(d.label, d.score, np.zeros(4), (T_cam_table @ d.pose)[:3, :3], (T_cam_table @ d.pose)[:3, 3])
        for d in result.detections
    ]
    img = draw_detections(result.image, result.intrinsics.K, shown, model_sizes({d.label for d in shown}))
    for d in shown:  # axes: x red, y green, z blue, 3 cm
        axes = np.array([[0, 0, 0], [0.03, 0, 0], [0, 0.03, 0], [0, 0, 0.03]])
        px = project(result.intrinsics.K, d.T, axes).round().astype(int)
        for k, col in zip((1, 2, 3), ((255, 0, 0), (0, 200, 0), (0, 0, 255)), strict=True):
            cv2.line(img, tuple(px[0]), tuple(px[k]), col, 2, cv2.LINE_AA)
    for i, text in enumerate(result.predicates):
        cv2.putText(img, text, (10, 20 + 18 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.putText(img, text, (10, 20 + 18 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    bop.atomic_write_png(paths["overlay"], cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return paths
