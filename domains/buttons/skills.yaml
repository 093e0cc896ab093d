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
      world_yaw: 0.2500271
      xyz:
      - -1.7e-06
      - -1.0e-07
      - 0.0749998
      quat_xyzw:
      - 1.0
      - 1.353e-05
      - -4.31e-06
      - -1.9e-07
  - move:
      ref: ?slot
      mode: linear
      world_yaw: 0.249972
      xyz:
      - -7.1e-06
      - 1.66e-05
      - 0.0149995
      quat_xyzw:
      - 1.0
      - -1.399e-05
      - -4.07e-06
      - -2.991e-05
  - open
  - move:
      ref: ?slot
      mode: linear
      world_yaw: 0.2499989
      xyz:
      - -4.6e-06
      - 2.9e-06
      - 0.0750009
      quat_xyzw:
      - 1.0
      - -5.3e-07
      - -2.37e-06
      - -6.1e-07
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
      world_yaw: -0.3001089
      xyz:
      - 1.13e-05
      - 3.02e-05
      - 0.0749984
      quat_xyzw:
      - 1.0
      - -5.447e-05
      - 3.282e-05
      - -7.189e-05
  - move:
      ref: ?slot
      mode: linear
      world_yaw: -0.3001941
      xyz:
      - 4.22e-05
      - 7.79e-05
      - 0.0150029
      quat_xyzw:
      - 0.99999997
      - -9.701e-05
      - 0.00012326
      - -0.0001973
  - open
  - move:
      ref: ?slot
      mode: linear
      world_yaw: -0.3000017
      xyz:
      - -4.8e-06
      - -3.5e-06
      - 0.0750009
      quat_xyzw:
      - 1.0
      - -8.7e-07
      - -2.35e-06
      - 2.98e-06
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
      world_yaw: 3.9e-06
      xyz:
      - -4.6e-06
      - -5.3e-06
      - 0.0719964
      quat_xyzw:
      - 1.0
      - -1.98e-06
      - -5.97e-06
      - 1.98e-06
  - move:
      ref: ?largebutton
      mode: linear
      world_yaw: 6.4e-06
      xyz:
      - -6.7e-06
      - 2.0e-07
      - 0.0120013
      quat_xyzw:
      - 1.0
      - -7.1e-07
      - -2.04e-06
      - 5.1e-07
  - close
  - move:
      ref: ?largebutton
      mode: linear
      world_yaw: 6.3e-06
      xyz:
      - -7.8e-06
      - -1.1e-06
      - 0.0720017
      quat_xyzw:
      - 1.0
      - -7.7e-07
      - -4.88e-06
      - 3.39e-06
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
      world_yaw: 2.11e-05
      xyz:
      - -4.0e-07
      - -2.8e-06
      - 0.0729983
      quat_xyzw:
      - 1.0
      - -3.52e-06
      - -1.13e-06
      - 1.63e-06
  - move:
      ref: ?smallbutton
      mode: linear
      world_yaw: 2.71e-05
      xyz:
      - -6.2e-06
      - 0.0
      - 0.0130013
      quat_xyzw:
      - 1.0
      - -5.0e-07
      - -1.44e-06
      - 4.1e-07
  - close
  - move:
      ref: ?smallbutton
      mode: linear
      world_yaw: -7.01e-05
      xyz:
      - -7.0e-07
      - 1.77e-05
      - 0.0730001
      quat_xyzw:
      - 1.0
      - -4.911e-05
      - 1.951e-05
      - -4.01e-05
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
      world_yaw: -0.3000025
      xyz:
      - -1.2e-06
      - -1.5e-06
      - 0.0749997
      quat_xyzw:
      - 1.0
      - -1.26e-06
      - -2.82e-06
      - 4.04e-06
  - move:
      ref: ?slot
      mode: linear
      world_yaw: -0.3000019
      xyz:
      - -4.8e-06
      - -3.8e-06
      - 0.0150008
      quat_xyzw:
      - 1.0
      - -9.4e-07
      - -1.94e-06
      - 2.57e-06
  - close
  - move:
      ref: ?slot
      mode: linear
      world_yaw: -0.3000236
      xyz:
      - -1.8e-06
      - 2.1e-06
      - 0.0750014
      quat_xyzw:
      - 1.0
      - -1.18e-05
      - 6.0e-06
      - -1.203e-05
