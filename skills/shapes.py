"""The collision geometry of every object the cell knows by name, built in any pybullet client.

One definition serves the simulated cell (where the shapes are the physical bodies) and the robot's
world model (where they stand at their perceived poses), so the robot plans against the same geometry
the simulator makes it touch: a button is its catalogue cylinders, a board its concave mesh with the
holes kept, a user's object the convex hull of its mesh.
"""

from __future__ import annotations

import pybullet as pb

from domains import pose as P
from domains import user_objects
from domains.buttons.catalogue import BOARDS, BUTTONS, LOOK_ALIKES, UNKNOWN_BUTTON
from domains.meshes import board_files


def collision_shape(client: int, name: str) -> int:
    """A collision shape id for the catalogue object or user object `name` (an undecided look-alike,
    `unknown_button`, has the body both look-alikes share)."""
    name = LOOK_ALIKES[0] if name == UNKNOWN_BUTTON else name
    if name in BUTTONS:
        parts = BUTTONS[name].parts
        return pb.createCollisionShapeArray(
            [pb.GEOM_CYLINDER] * len(parts),
            radii=[c.radius for c in parts],
            lengths=[c.length for c in parts],
            collisionFramePositions=[[0, 0, c.z] for c in parts],
            physicsClientId=client,
        )
    if name in BOARDS:
        path = str(board_files(BOARDS[name]))
        return pb.createCollisionShape(
            pb.GEOM_MESH, fileName=path, flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client
        )
    spec = user_objects.load(name)
    if spec is None:
        known = sorted({*BUTTONS, *BOARDS, UNKNOWN_BUTTON, *user_objects.all_objects()})
        raise KeyError(f"no geometry for {name!r}; known objects: {', '.join(known)}")
    return pb.createCollisionShape(pb.GEOM_MESH, fileName=spec.mesh_file, physicsClientId=client)


CAMERA_HOUSING = (0.103, 0.039, 0.126)  # m, an Azure Kinect's housing: x across the image, y down, z along view


def camera_housing(client: int, camera_pose) -> int:
    """The camera as an obstacle: a collision-only box behind its optical centre (nothing to render, so
    it never appears in its own image), placed from the camera's calibration."""
    half = [v / 2 for v in CAMERA_HOUSING]
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    pos, quat = P.to_xyz_quat(camera_pose @ P.make((0, 0, -CAMERA_HOUSING[2] / 2 - 0.005)))
    return pb.createMultiBody(0, col, -1, pos, quat, physicsClientId=client)
