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
