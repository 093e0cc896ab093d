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
    """A user catalogue of the module's own (`TEACHCELL_OBJECTS`) holding two of bench/decoys.py's
    untrained look-alikes, made by its own `lookalike_objects`: the yellow puck the size of the safety
    button's head and the blue cap the size of a small button's head, neither with a design on its face."""
    from bench.decoys import LOOKALIKES, lookalike_objects

    root = tmp_path_factory.mktemp("lookalikes") / "catalogue"
    mp = pytest.MonkeyPatch()
    mp.setenv("TEACHCELL_OBJECTS", str(root.resolve()))  # undone after the module: the maker sets it too
    lookalike_objects(root, {name: LOOKALIKES[name] for name in ("puck_yellow", "cap_blue")})
    yield root
    mp.undo()


@pytest.fixture(scope="module")
def puck(lookalike_catalogue):
    return "puck_yellow"


@pytest.fixture(scope="module")
def cap(lookalike_catalogue):
    return "cap_blue"


@pytest.fixture(scope="session")
def two_boards_view():
    """The cell camera's view of board2 beside board3's end, both in one band of columns
    (`tests.views.table_view`): a board search's restarts and the pair rules of the boards' lengths are
    each tested on it, so it is rendered once."""
    import numpy as np

    from app.scene import Placement
    from tests.views import table_view

    return table_view(
        (
            Placement("board3", (0.46, -0.12), -np.pi / 2 + 0.1, "flat"),
            Placement("board2", (0.36, -0.02), 0.1, "flat"),
        )
    )
