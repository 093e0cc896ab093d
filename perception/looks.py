"""Several looks at one still scene fused into one reading: per object, the median of its positions and
the rotation nearest the mean of its rotations.

One look is a sample of the perception's error. Where it leaves the state impossible (a button standing
upright at a height that is neither the table's nor a seat's, which the taught skills can do nothing
with), a robot looks again rather than give up: the pose seen over a few frames errs less than any one
of them. The oracle at 2 mm reads a truly seated button seated in 52 % of single looks
(bench/seated_noise.py): the seat's test is 3 mm along the slot's axis, and one look's error in the
button's height over its seat is about as large (button and board each off by their own noise).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from perception.plugin import Detection


def mean_rotation(rotations: list[np.ndarray]) -> np.ndarray:
    """The rotation nearest (in the Frobenius norm) the elementwise mean of `rotations`."""
    u, _, vt = np.linalg.svd(np.mean(rotations, axis=0))
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def fuse(looks: list[list[Detection]]) -> list[Detection]:
    """One reading from several looks at a scene that did not move between them. A named object seen in
    more than half the looks is kept at the median of its positions (per coordinate: one wild look does
    not move it) with the mean of its rotations, its label the most frequent one and its score the mean;
    one seen in fewer is dropped, as a reading the other looks contradict. Unnamed (ambiguous) readings
    cannot be matched across looks and are kept from the first look."""
    if len(looks) == 1:
        return list(looks[0])
    seen: dict[str, list[Detection]] = {}
    for look in looks:
        for d in look:
            if d.name is not None:
                seen.setdefault(d.name, []).append(d)
    out = []
    for name, readings in seen.items():
        if 2 * len(readings) <= len(looks):
            continue
        pose = np.eye(4)
        pose[:3, :3] = mean_rotation([d.pose[:3, :3] for d in readings])
        pose[:3, 3] = np.median([d.pose[:3, 3] for d in readings], axis=0)
        label = Counter(d.label for d in readings).most_common(1)[0][0]
        out.append(Detection(label, pose, float(np.mean([d.score for d in readings])), name))
    return out + [d for d in looks[0] if d.name is None]
