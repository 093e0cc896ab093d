# Pick the large (safety) button from the table and insert it into a slot of the 2-slot board.
# The mushroom head is grasped 29 mm above the button's bottom, as the small heads are: the tcp sits
# 12 mm above the fingertips, which then clear the board by 3 mm once the button is seated.
version: 1
scene:
  seed: 102
  objects:
    board2: {xy: [0.46, -0.16], yaw: 0.25}
    board3: {xy: [0.45, 0.12], yaw: -0.3}
    red_button: {xy: [0.56, 0.02], yaw: 0.0}
    arrow_button: {xy: [0.36, 0.26], yaw: 0.0}
    safety_button: {xy: [0.35, -0.02], yaw: 0.0}
actions:
  - name: pick_large
    steps:
      - move: {ref: safety_button, xyz: [0, 0, 0.072], rpy_deg: [180, 0, 0], mode: joint}
      - move: {ref: safety_button, xyz: [0, 0, 0.012], rpy_deg: [180, 0, 0], mode: linear}
      - close
      - move: {ref: safety_button, xyz: [0, 0, 0.072], rpy_deg: [180, 0, 0], mode: linear}
  - name: insert_large
    steps:
      - move: {ref: board2_slot1, xyz: [0, 0, 0.075], rpy_deg: [180, 0, 0], mode: joint}
      - move: {ref: board2_slot1, xyz: [0, 0, 0.015], rpy_deg: [180, 0, 0], mode: linear}
      - open
      - move: {ref: board2_slot1, xyz: [0, 0, 0.075], rpy_deg: [180, 0, 0], mode: linear}
