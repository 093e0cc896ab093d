# Pick a small button (red) from the table and insert it into a slot of the 3-slot board.
# Poses are the tool (tcp) pose in the reference object's frame: metres and degrees (roll, pitch, yaw).
# A button's frame is at its bounding-box centre, z up its axis; a slot's frame is on the board's top
# surface at the hole's centre. rpy_deg [180, 0, 0] points the tool straight down.
version: 1
scene:
  seed: 101
  objects:
    board2: {xy: [0.46, -0.16], yaw: 0.25}
    board3: {xy: [0.45, 0.12], yaw: -0.3}
    red_button: {xy: [0.36, -0.01], yaw: 0.0}
    arrow_button: {xy: [0.56, 0.02], yaw: 0.0}
    safety_button: {xy: [0.34, 0.24], yaw: 0.0}
actions:
  - name: pick_small
    steps:
      - move: {ref: red_button, xyz: [0, 0, 0.073], rpy_deg: [180, 0, 0], mode: joint}
      - move: {ref: red_button, xyz: [0, 0, 0.013], rpy_deg: [180, 0, 0], mode: linear}
      - close
      - move: {ref: red_button, xyz: [0, 0, 0.073], rpy_deg: [180, 0, 0], mode: linear}
  - name: insert_small
    steps:
      - move: {ref: board3_slot2, xyz: [0, 0, 0.075], rpy_deg: [180, 0, 0], mode: joint}
      - move: {ref: board3_slot2, xyz: [0, 0, 0.015], rpy_deg: [180, 0, 0], mode: linear}
      - open
      - move: {ref: board3_slot2, xyz: [0, 0, 0.075], rpy_deg: [180, 0, 0], mode: linear}
