"""Names and dimensions of the robot that every skill agrees on (metres, radians).

The gripper is a pneumatic parallel gripper: two prismatic fingers, mechanically coupled so they move
symmetrically (a rack and pinion in the real part, a gear constraint here), either commanded fully open
or closed with a fixed force, as a valve-driven cylinder would be. Its stroke opens to 50 mm so the
40 mm safety-button head fits with clearance; pads are 45 mm long so a grasp can reach a button's head
while the tips stay clear of the board.
"""

from __future__ import annotations

from pathlib import Path

URDF_PATH = Path(__file__).resolve().parent / "robot" / "a0509.urdf"

ARM_JOINTS: tuple[str, ...] = tuple(f"joint_{i}" for i in range(1, 7))
FINGER_JOINTS: tuple[str, str] = ("finger_left_joint", "finger_right_joint")
TCP_FRAME = "tcp"
FLANGE_FRAME = "link_6"

GRIPPER_BODY = (0.05, 0.08, 0.06)  # x, y, z of the gripper housing on the flange
FINGER_PAD = (0.016, 0.008, 0.045)  # width (x), thickness (y), length (z) of each finger
FINGER_STROKE = 0.025  # travel of each finger from the centre line: opening 0..50 mm
FINGER_FORCE = 10.0  # N per finger: a small pneumatic gripper throttled for 15-30 g parts. At 40 N pybullet's
# soft contacts let the pads sink 2 mm into a button head and shove it 1.6 mm off-centre (measured).
# N per finger opening: the valve's other port takes line pressure, unthrottled (a regulator on the closing
# port alone is how a pneumatic gripper is set for light parts). At 10 N the pads stayed shut on a safety
# button's head now and then (pybullet put the contact normals between pad and cylinder on the pad's far
# side, so each finger pushed against about its own force: bench/solve.py seed 67); 20 N frees them.
FINGER_OPEN_FORCE = 20.0
TCP_FROM_FLANGE = GRIPPER_BODY[2] + FINGER_PAD[2] - 0.012  # between the pads, 12 mm up from the tips

ARM_ACCELERATION_LIMIT = 4.0  # rad/s^2, a conservative collaborative-robot setting
ARM_JERK_LIMIT = 40.0  # rad/s^3
ARM_SPEED_SCALE = 0.5  # fraction of the URDF velocity limit used by default motions
