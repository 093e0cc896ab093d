"""Every object teachcell knows, whichever catalogue it comes from, and its mesh.

Buttons and screws are both coaxial stacks (`ButtonSpec`); boards are blocks with holes. Datasets,
rendering and metrics look objects up here so a new catalogue needs no change to them.
"""

from __future__ import annotations

from functools import cache

import trimesh

from domains.buttons.catalogue import BOARDS, BUTTONS
from domains.meshes import board_mesh, button_mesh
from domains.objects import BoardSpec, ButtonSpec
from domains.screws.catalogue import SCREWS

SPECS: dict[str, ButtonSpec | BoardSpec] = {**BOARDS, **BUTTONS, **SCREWS}


def spec(name: str) -> ButtonSpec | BoardSpec:
    if name not in SPECS:
        raise KeyError(f"unknown object {name!r}; known: {', '.join(SPECS)}")
    return SPECS[name]


@cache
def mesh(name: str) -> trimesh.Trimesh:
    s = spec(name)
    return board_mesh(s) if isinstance(s, BoardSpec) else button_mesh(s)
