"""`oracle`: the reference perception, reading poses straight from the simulator.

It is the one plugin allowed to query simulator truth, and says so: it exists to separate planning and
execution failures from perception failures. Optional seeded Gaussian pose noise (mm, degrees) and
detection dropout turn it into a controlled stand-in for an imperfect detector; hidden faces make the
look-alikes unknown until one is held up to the camera.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from domains.buttons.catalogue import LOOK_ALIKES, UNKNOWN_BUTTON
from perception.plugin import Detection, Observation, Perception, TruthSource

READABLE_HEIGHT = 0.12  # m above the table


class OraclePerception(Perception):
    name = "oracle"
    description = "simulator poses (uses simulator truth), with optional seeded pose noise and dropout"
    uses_simulator_truth = True

    def __init__(
        self,
        noise_mm: float = 0.0,
        noise_deg: float = 0.0,
        dropout: float = 0.0,
        seed: int = 0,
        hide_faces: bool = False,
        readable_height: float = READABLE_HEIGHT,
    ):
        if noise_mm < 0 or noise_deg < 0 or not 0 <= dropout < 1:
            raise ValueError("oracle: noise must be >= 0 and dropout in [0, 1)")
        self.noise_mm, self.noise_deg, self.dropout = noise_mm, noise_deg, dropout
        # `hide_faces`: the look-alikes' faces can be read only when lifted above `readable_height`
        # (held up to the camera); below it they are reported as `unknown_button`, unnamed
        self.hide_faces, self.readable_height = hide_faces, readable_height
        self.rng = np.random.default_rng(seed)

    def perceive(self, observation: Observation, truth: TruthSource | None = None) -> list[Detection]:
        if truth is None:
            raise ValueError("oracle perception needs the simulator (a truth source)")
        out = []
        for name in observation.inventory:
            pose = truth.pose(name).copy()
            if self.dropout and self.rng.random() < self.dropout:
                continue
            if self.noise_mm:
                pose[:3, 3] += self.rng.normal(0.0, self.noise_mm / 1000.0, 3)
            if self.noise_deg:
                rotvec = self.rng.normal(0.0, np.radians(self.noise_deg), 3)
                pose[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix() @ pose[:3, :3]
            if self.hide_faces and name in LOOK_ALIKES and pose[2, 3] < self.readable_height:
                out.append(Detection(UNKNOWN_BUTTON, pose, 1.0, None))
                continue
            out.append(Detection(name, pose, 1.0, name))
        return out
