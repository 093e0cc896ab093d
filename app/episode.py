"""An episode you can watch: `teachcell solve --record DIR` writes what happened, `teachcell show DIR`
makes it one page.

The recorder writes, as the episode runs: every perception's camera image with its detections, axes
and predicates drawn (`perception/NNN.png`); each attempt's behaviour tree with every node's final
status (`tree_N.png`) and all plans with how each action ended (`plans.png`); a GIF of the episode
from a viewer camera beside the cell (`episode.gif`); the robot's commanded joint and gripper stream
(`robot/trajectory.csv`, see docs/record_format.md); and the solve report (`report.json`).
`episode.json` indexes them all; app/show.py makes the page from it.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from domains import atomic
from perception import bop
from perception.camera import Intrinsics, look_at
from perception.overlay import draw_perception
from skills.trajectory import CONTROL_DT
from skills.trees import render_plans_png, render_status_png

VIEWER = Intrinsics(480, 270, 390.0, 390.0, 240.0, 135.0)  # a small wide view: the GIF is an overview
VIEWER_OFFSET = (0.75, -1.0, 0.75)  # m from the table centre: front-left, above
GIF_FPS = 5


class EpisodeRecorder:
    def __init__(self, out: str | Path, cell, fps: int = GIF_FPS):
        from PIL import Image  # noqa: F401  (fail here, before the episode, if Pillow is missing)

        self.out = Path(out)
        (self.out / "perception").mkdir(parents=True, exist_ok=True)
        self.cell = cell
        cell.record_robot(self.out / "robot")
        cx, cy = cell.scene.table_centre
        target = np.array([cx, cy, 0.05])
        self.viewer_pose = look_at(target + VIEWER_OFFSET, target)
        self.every = max(1, round(1.0 / (fps * CONTROL_DT)))
        self.fps = fps
        self.steps = 0
        self.frames: list = []  # palette images: a minute of episode is a few MB
        self.perceptions: list[dict] = []
        self.trees: list[str] = []
        self.roots: list = []
        cell.watchers.append(self._tick)
        self._tick(cell, force=True)

    def _tick(self, cell, force: bool = False) -> None:
        self.steps += 1
        if not force and self.steps % self.every:
            return
        from PIL import Image

        rgb = cell.render(VIEWER, self.viewer_pose).rgb
        self.frames.append(Image.fromarray(rgb).quantize(colors=128, method=Image.Quantize.MEDIANCUT))

    def perceived(self, obs, detections, state) -> None:
        """Called by the executor after each perception with what that perception had."""
        from domains.atoms import format_state

        image = obs.image
        if image is None:  # the oracle looks at nothing; show the camera's view of what it reported
            image = self.cell.camera().frame().rgb
        predicates = format_state(state)
        n = len(self.perceptions) + 1
        title = f"perception {n} at t = {obs.time:.1f} s"
        drawn = draw_perception(image, obs.intrinsics, obs.camera_pose, detections, predicates, title)
        name = f"perception/{n:03d}.png"
        bop.atomic_write_png(self.out / name, cv2.cvtColor(drawn, cv2.COLOR_RGB2BGR))
        self.perceptions.append(
            {
                "image": name,
                "time": obs.time,
                "predicates": predicates,
                "detections": [
                    {"label": d.label, "name": d.name, "score": d.score, "position_mm": (d.pose[:3, 3] * 1000).tolist()}
                    for d in detections
                ],
            }
        )

    def tree(self, root, attempt: int) -> None:
        """After each attempt's tree has finished ticking."""
        self.roots.append(root)
        path = render_status_png(root, self.out / f"tree_{attempt}.png")
        if path:
            self.trees.append(f"tree_{attempt}.png")

    def finish(self, report) -> Path:
        self.cell.watchers.remove(self._tick)
        self._tick(self.cell, force=True)
        files = {"perceptions": self.perceptions, "trees": self.trees}
        if self.roots and render_plans_png(self.roots, self.out / "plans.png"):
            files["plans"] = "plans.png"
        if self.frames:
            tmp = self.out / "episode.tmp.gif"
            self.frames[0].save(
                tmp, save_all=True, append_images=self.frames[1:], duration=int(1000 / self.fps), loop=0
            )
            tmp.replace(self.out / "episode.gif")
            files["video"] = "episode.gif"
        files["robot"] = "robot/trajectory.csv"
        atomic.write_json(self.out / "report.json", report.to_dict())
        files["report"] = "report.json"
        atomic.write_json(self.out / "episode.json", files)
        return self.out
