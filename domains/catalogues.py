"""Every object teachcell knows, whichever catalogue it comes from, and its mesh.

Buttons and screws are both coaxial stacks (`ButtonSpec`); boards are blocks with holes; a user's own
objects (`MeshSpec`) are mesh files with computed resting poses. Datasets,
rendering and metrics look objects up here so a new catalogue needs no change to them.
"""

from __future__ import annotations

from functools import cache

import trimesh

from domains import user_objects
from domains.buttons.catalogue import BOARDS, BUTTONS
from domains.meshes import board_mesh, button_mesh
from domains.objects import BoardSpec, ButtonSpec
from domains.screws.catalogue import SCREWS
from domains.user_objects import MeshSpec

SPECS: dict[str, ButtonSpec | BoardSpec] = {**BOARDS, **BUTTONS, **SCREWS}


def spec(name: str) -> ButtonSpec | BoardSpec | MeshSpec:
    """A shipped object, else one from the user catalogue (`teachcell objects add`)."""
    if name in SPECS:
        return SPECS[name]
    user = user_objects.load(name)
    if user is None:
        known = [*SPECS, *user_objects.all_objects()]
        raise KeyError(f"unknown object {name!r}; known: {', '.join(known)}")
    return user


def is_known(name: str) -> bool:
    return name in SPECS or user_objects.load(name) is not None


@cache
def mesh(name: str) -> trimesh.Trimesh:
    s = spec(name)
    if isinstance(s, MeshSpec):
        return s.mesh()
    return board_mesh(s) if isinstance(s, BoardSpec) else button_mesh(s)
