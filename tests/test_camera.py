"""The rendered image obeys the pinhole model that perception assumes, pixel for pixel."""

from __future__ import annotations

import cv2
import numpy as np
import pybullet as pb

from domains import pose as P
from perception.camera import AZURE_KINECT_1280x720, gl_view, look_at


def test_project_matches_opencv():
    k = AZURE_KINECT_1280x720
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.3, 0.3, 50), rng.uniform(-0.2, 0.2, 50), rng.uniform(0.3, 1.0, 50)])
    ours = k.project(pts)
    cv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k.K, np.zeros(5))
    assert np.abs(ours - cv[:, 0, :]).max() < 1e-9


def test_rendered_sphere_lands_where_opencv_projects_it():
    k = AZURE_KINECT_1280x720
    cam = look_at((0.7, 0.05, 0.4), (0.4, 0.0, 0.0))
    client = pb.connect(pb.DIRECT)
    try:
        points = [(0.4, 0.0, 0.0), (0.25, -0.2, 0.05), (0.55, 0.25, 0.1), (0.3, 0.3, 0.0)]
        ids = []
        for xyz in points:
            vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.004, rgbaColor=[1, 0, 0, 1], physicsClientId=client)
            ids.append(pb.createMultiBody(0, -1, vis, xyz, physicsClientId=client))
        _, _, _, _, seg = pb.getCameraImage(
            k.width, k.height, gl_view(cam), k.gl_projection(), renderer=pb.ER_TINY_RENDERER, physicsClientId=client
        )
        seg = np.asarray(seg).reshape(k.height, k.width)
        world_to_cam = P.inverse(cam)
        errors = []
        for body, xyz in zip(ids, points, strict=True):
            ys, xs = np.nonzero(seg == body)
            assert len(xs) > 20
            pc = (world_to_cam @ np.r_[xyz, 1])[:3]
            uv, _ = cv2.projectPoints(pc[None], np.zeros(3), np.zeros(3), k.K, np.zeros(5))
            centroid = np.array([xs.mean(), ys.mean()])
            errors.append(np.linalg.norm(centroid - uv[0, 0]))
        assert max(errors) < 0.25, errors
    finally:
        pb.disconnect(client)
