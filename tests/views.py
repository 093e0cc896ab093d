"""Rendered views of placed scenes, for tests that hold a perception guess against an image."""

from __future__ import annotations


def table_view(placements, camera=None, arrange=None, clutter=()) -> tuple:
    """The cell camera's image of a scene with these placements: (rgb, K, camera-to-table transform,
    each placed object's true pose in the table frame), what edge-alignment tests hold a guess against.
    `camera`: an `app.scene.CameraSpec` in its place (a near view, say). `arrange(cell)`: moves parts
    where no placement can put them (on a board's top, tipped in a hole) before the image is taken.
    `clutter`: placements of user objects the scene holds beside its parts (`SceneSpec.clutter`)."""
    import numpy as np

    from app.cell import Cell
    from app.scene import CameraSpec, SceneSpec

    placements = tuple(placements)
    with Cell(SceneSpec(seed=0, placements=placements, camera=camera or CameraSpec(), clutter=tuple(clutter))) as cell:
        if arrange is not None:
            arrange(cell)
        T_cam_table = np.linalg.inv(cell.camera_pose) @ cell.marker_pose()
        to_table = np.linalg.inv(cell.marker_pose())
        truth = {p.name: to_table @ cell.pose(p.name) for p in (*placements, *clutter)}
        return cell.render().rgb, cell.scene.camera.intrinsics.K, T_cam_table, truth


def error_mm(found, truth, name: str) -> float:
    """Position error (mm) of a found pose against the true one; a board's in the world-frame slot
    rule's frame (`BoardSpec.canonical`), since the camera cannot tell its ends apart."""
    from domains import pose as P
    from domains.buttons.catalogue import BOARDS

    if name in BOARDS:
        found, truth = BOARDS[name].canonical(found), BOARDS[name].canonical(truth)
    return P.error(found, truth)[0] * 1000
