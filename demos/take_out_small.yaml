# Take a small button (arrow) out of a slot, then insert it into another board's slot.
# The second action has the same schema as insert_small and merges with it when both are taught.
version: 1
scene:
  seed: 103
  objects:
    board2: {xy: [0.46, -0.16], yaw: 0.25}
    board3: {xy: [0.45, 0.12], yaw: -0.3}
    red_button: {xy: [0.56, 0.02], yaw: 0.0}
    arrow_button: {slot: board3_slot1}
    safety_button: {xy: [0.34, 0.24], yaw: 0.0}
actions:
  - name: take_out_small
    steps:
      - move: {ref: board3_slot1, xyz: [0, 0, 0.075], rpy_deg: [180, 0, 0], mode: joint}
      - move: {ref: board3_slot1, xyz: [0, 0, 0.015], rpy_deg: [180, 0, 0], mode: linear}
      - close
      - move: {ref: board3_slot1, xyz: [0, 0, 0.075], rpy_deg: [180, 0, 0], mode: linear}
  - name: insert_small
    steps:
      - move: {ref: board2_slot2, xyz: [0, 0, 0.075], rpy_deg: [180, 0, 0], mode: joint}
      - move: {ref: board2_slot2, xyz: [0, 0, 0.015], rpy_deg: [180, 0, 0], mode: linear}
      - open
      - move: {ref: board2_slot2, xyz: [0, 0, 0.075], rpy_deg: [180, 0, 0], mode: linear}
