"""Shared fixtures: a kinematics model (slow-ish to build) and scene helpers."""

from __future__ import annotations

import os
import tempfile

import pytest

os.environ.setdefault("TEACHCELL_CACHE", os.path.join(tempfile.gettempdir(), "teachcell-test-cache"))


@pytest.fixture(scope="session")
def kinematics():
    from skills.ik import Kinematics

    return Kinematics()


@pytest.fixture(scope="module")
def lookalike_catalogue(tmp_path_factory):
    """A user catalogue of the module's own (`TEACHCELL_OBJECTS`) holding two untrained look-alikes:
    a yellow puck the size of the safety button's head and a blue cap the size of a small button's
    head, neither with a design on its face (bench/decoys.py's LOOKALIKES)."""
    import trimesh

    from domains import user_objects

    root = tmp_path_factory.mktemp("lookalikes")
    mp = pytest.MonkeyPatch()
    mp.setenv("TEACHCELL_OBJECTS", str(root / "catalogue"))
    for name, radius, height, rgba in (
        ("puck_yellow", 0.02, 0.014, (0.9, 0.75, 0.1, 1.0)),  # the safety button's yellow
        ("cap_blue", 0.014, 0.022, (0.15, 0.3, 0.8, 1.0)),
    ):
        stl = root / f"{name}.stl"
        trimesh.creation.cylinder(radius=radius, height=height, sections=48).export(stl)
        user_objects.add_object(name, stl, "m", symmetry="z", rgba=rgba)
    yield root
    mp.undo()


@pytest.fixture(scope="module")
def puck(lookalike_catalogue):
    return "puck_yellow"


@pytest.fixture(scope="module")
def cap(lookalike_catalogue):
    return "cap_blue"
