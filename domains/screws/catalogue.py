"""Screws of the thesis's ScrewPose set, with ISO dimensions (metres).

M6x30 hex head (ISO 4017: across flats 10, head 4), M8x16 button head (ISO 7380: head 14 x 4.4),
M8x25 and M8x50 socket head cap (ISO 4762: head 13 x 8), and the M4x40 countersunk (ISO 10642: head
8.96 x 2.48, total length 40) that the thesis renders as an unlabelled decoy. Each is a coaxial stack,
shank first; a screw lies on its side (on the shank's tip and the head's rim) or, with a flat head,
stands on it. The countersunk head is approximated by a cylinder of its mean diameter.
"""

from __future__ import annotations

from domains.objects import ButtonSpec, Cylinder

_STEEL = (0.62, 0.63, 0.66, 1.0)
_BLACK_OXIDE = (0.16, 0.16, 0.18, 1.0)
_ZINC = (0.78, 0.78, 0.74, 1.0)
_DENSITY = 7850.0  # kg/m^3


def _screw(name, d, shank, head_d, head_k, rgba, flat_head, hex_head=False) -> ButtonSpec:
    total = shank + head_k
    z0 = -total / 2
    parts = (Cylinder(d / 2, shank, z0 + shank / 2), Cylinder(head_d / 2, head_k, z0 + shank + head_k / 2))
    mass = _DENSITY * 3.1416 * ((d / 2) ** 2 * shank + (head_d / 2) ** 2 * head_k)
    rests = (("side", 0.75), ("on_head", 0.25)) if flat_head else (("side", 1.0),)
    return ButtonSpec(
        name, "Screw", parts, mass, rgba, "plain", grasp_height=0.0, rests=rests, head_sections=6 if hex_head else 0
    )


# hex head: the prism's circumradius is across-flats / sqrt(3)
M6X30_HEX = _screw("m6x30_hex", 0.006, 0.030, 2 * 0.010 / 3**0.5, 0.004, _ZINC, True, hex_head=True)
M8X16_ROUND = _screw("m8x16_round", 0.008, 0.016, 0.014, 0.0044, _STEEL, False)
M8X25_SOCKET = _screw("m8x25_socket", 0.008, 0.025, 0.013, 0.008, _BLACK_OXIDE, True)
M8X50_SOCKET = _screw("m8x50_socket", 0.008, 0.050, 0.013, 0.008, _BLACK_OXIDE, True)
M4X40_COUNTERSUNK = _screw("m4x40_countersunk", 0.004, 0.040 - 0.00248, (0.00896 + 0.004) / 2, 0.00248, _ZINC, False)

SCREWS: dict[str, ButtonSpec] = {
    s.name: s for s in (M6X30_HEX, M8X16_ROUND, M8X25_SOCKET, M8X50_SOCKET, M4X40_COUNTERSUNK)
}
