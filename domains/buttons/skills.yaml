version: 1
actions:
- name: insert_large
  cost: 50
  demos: 1
  parameters:
  - - ?largebutton
    - LargeButton
  - - ?slot
    - Slot
  - - ?gripper
    - Gripper
  preconditions:
  - is_grasped(?largebutton, ?gripper)
  - is_slot_empty(?slot)
  add:
  - is_button_in_slot(?largebutton, ?slot)
  - is_gripper_empty(?gripper)
  delete:
  - is_grasped(?largebutton, ?gripper)
  - is_slot_empty(?slot)
  steps:
  - move:
      ref: ?slot
      mode: joint
      world_yaw: 0.2499988
      xyz:
      - 9.0e-07
      - 0.0
      - 0.0750001
      quat_xyzw:
      - 1.0
      - -5.8e-07
      - 2.37e-06
      - -1.0e-07
  - move:
      ref: ?slot
      mode: linear
      world_yaw: 0.2500002
      xyz:
      - -3.4e-06
      - 2.3e-06
      - 0.0150008
      quat_xyzw:
      - 1.0
      - 1.1e-07
      - -1.2e-07
      - 1.9e-07
  - open
  - move:
      ref: ?slot
      mode: linear
      world_yaw: 0.2500001
      xyz:
      - -3.8e-06
      - 2.6e-06
      - 0.0750011
      quat_xyzw:
      - 1.0
      - 3.0e-08
      - -1.4e-07
      - -2.0e-08
- name: insert_small
  cost: 50
  demos: 2
  parameters:
  - - ?smallbutton
    - SmallButton
  - - ?slot
    - Slot
  - - ?gripper
    - Gripper
  preconditions:
  - is_grasped(?smallbutton, ?gripper)
  - is_slot_empty(?slot)
  add:
  - is_button_in_slot(?smallbutton, ?slot)
  - is_gripper_empty(?gripper)
  delete:
  - is_grasped(?smallbutton, ?gripper)
  - is_slot_empty(?slot)
  steps:
  - move:
      ref: ?slot
      mode: joint
      world_yaw: -0.2999997
      xyz:
      - -0.0
      - -2.0e-07
      - 0.075
      quat_xyzw:
      - 1.0
      - 1.5e-07
      - -7.0e-08
      - 4.9e-07
  - move:
      ref: ?slot
      mode: linear
      world_yaw: -0.2999992
      xyz:
      - -3.6e-06
      - -2.5e-06
      - 0.0150007
      quat_xyzw:
      - 1.0
      - 3.8e-07
      - -2.9e-07
      - 6.6e-07
  - open
  - move:
      ref: ?slot
      mode: linear
      world_yaw: -0.2999989
      xyz:
      - -4.2e-06
      - -3.1e-06
      - 0.075001
      quat_xyzw:
      - 1.0
      - 5.6e-07
      - -1.02e-06
      - 1.69e-06
- name: pick_large
  cost: 50
  demos: 1
  parameters:
  - - ?largebutton
    - LargeButton
  - - ?gripper
    - Gripper
  preconditions:
  - is_gripper_empty(?gripper)
  - is_on_table(?largebutton)
  add:
  - is_grasped(?largebutton, ?gripper)
  delete:
  - is_gripper_empty(?gripper)
  - is_on_table(?largebutton)
  steps:
  - move:
      ref: ?largebutton
      mode: joint
      world_yaw: 1.08e-05
      xyz:
      - -3.6e-06
      - -5.4e-06
      - 0.0719965
      quat_xyzw:
      - 1.0
      - 1.5e-06
      - -3.42e-06
      - 1.74e-06
  - move:
      ref: ?largebutton
      mode: linear
      world_yaw: 8.8e-06
      xyz:
      - -6.2e-06
      - 2.0e-07
      - 0.0120014
      quat_xyzw:
      - 1.0
      - 5.0e-07
      - -8.8e-07
      - 3.4e-07
  - close
  - move:
      ref: ?largebutton
      mode: linear
      world_yaw: 7.4e-06
      xyz:
      - -5.9e-06
      - 4.0e-07
      - 0.0720018
      quat_xyzw:
      - 1.0
      - -2.2e-07
      - 2.0e-08
      - -2.3e-07
- name: pick_small
  cost: 50
  demos: 1
  parameters:
  - - ?smallbutton
    - SmallButton
  - - ?gripper
    - Gripper
  preconditions:
  - is_gripper_empty(?gripper)
  - is_on_table(?smallbutton)
  add:
  - is_grasped(?smallbutton, ?gripper)
  delete:
  - is_gripper_empty(?gripper)
  - is_on_table(?smallbutton)
  steps:
  - move:
      ref: ?smallbutton
      mode: joint
      world_yaw: 2.67e-05
      xyz:
      - 1.4e-06
      - -2.5e-06
      - 0.0729985
      quat_xyzw:
      - 1.0
      - -7.2e-07
      - 3.34e-06
      - 3.9e-07
  - move:
      ref: ?smallbutton
      mode: linear
      world_yaw: 2.87e-05
      xyz:
      - -5.9e-06
      - 1.0e-07
      - 0.0130013
      quat_xyzw:
      - 1.0
      - 2.9e-07
      - -5.1e-07
      - 2.2e-07
  - close
  - move:
      ref: ?smallbutton
      mode: linear
      world_yaw: 2.81e-05
      xyz:
      - -5.7e-06
      - 2.0e-07
      - 0.0730017
      quat_xyzw:
      - 1.0
      - 1.0e-08
      - -4.0e-08
      - 0.0
- name: take_out_small
  cost: 50
  demos: 1
  parameters:
  - - ?smallbutton
    - SmallButton
  - - ?gripper
    - Gripper
  - - ?slot
    - Slot
  preconditions:
  - is_button_in_slot(?smallbutton, ?slot)
  - is_gripper_empty(?gripper)
  add:
  - is_grasped(?smallbutton, ?gripper)
  - is_slot_empty(?slot)
  delete:
  - is_button_in_slot(?smallbutton, ?slot)
  - is_gripper_empty(?gripper)
  steps:
  - move:
      ref: ?slot
      mode: joint
      world_yaw: -0.2999974
      xyz:
      - -7.0e-07
      - -1.5e-06
      - 0.0749998
      quat_xyzw:
      - 1.0
      - 1.31e-06
      - -1.91e-06
      - 3.69e-06
  - move:
      ref: ?slot
      mode: linear
      world_yaw: -0.2999991
      xyz:
      - -4.1e-06
      - -3.2e-06
      - 0.015001
      quat_xyzw:
      - 1.0
      - 4.4e-07
      - -5.2e-07
      - 9.0e-07
  - close
  - move:
      ref: ?slot
      mode: linear
      world_yaw: -0.3000001
      xyz:
      - -4.0e-06
      - -2.8e-06
      - 0.0750014
      quat_xyzw:
      - 1.0
      - -5.0e-08
      - 1.0e-08
      - -1.0e-07
