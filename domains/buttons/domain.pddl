(define (domain buttons-domain)
 (:requirements :strips :typing :action-costs)
 (:types
    button gripper slot - object
    largebutton smallbutton - button
 )
 (:predicates 
             (is_gripper_empty ?gripper - gripper)
             (is_grasped ?button - button ?gripper - gripper)
             (is_button_in_slot ?button - button ?slot - slot)
             (is_slot_empty ?slot - slot)
             (is_on_table ?button - button)
 )
 (:functions 
             (total-cost)
 )
 (:action insert_large
  :parameters ( ?largebutton - largebutton ?slot - slot ?gripper - gripper)
  :precondition (and (is_grasped ?largebutton ?gripper) (is_slot_empty ?slot))
  :effect (and (is_button_in_slot ?largebutton ?slot) (is_gripper_empty ?gripper) (not (is_grasped ?largebutton ?gripper)) (not (is_slot_empty ?slot)) (increase (total-cost) 50)))
 (:action insert_small
  :parameters ( ?smallbutton - smallbutton ?slot - slot ?gripper - gripper)
  :precondition (and (is_grasped ?smallbutton ?gripper) (is_slot_empty ?slot))
  :effect (and (is_button_in_slot ?smallbutton ?slot) (is_gripper_empty ?gripper) (not (is_grasped ?smallbutton ?gripper)) (not (is_slot_empty ?slot)) (increase (total-cost) 50)))
 (:action pick_large
  :parameters ( ?largebutton - largebutton ?gripper - gripper)
  :precondition (and (is_gripper_empty ?gripper) (is_on_table ?largebutton))
  :effect (and (is_grasped ?largebutton ?gripper) (not (is_gripper_empty ?gripper)) (not (is_on_table ?largebutton)) (increase (total-cost) 50)))
 (:action pick_small
  :parameters ( ?smallbutton - smallbutton ?gripper - gripper)
  :precondition (and (is_gripper_empty ?gripper) (is_on_table ?smallbutton))
  :effect (and (is_grasped ?smallbutton ?gripper) (not (is_gripper_empty ?gripper)) (not (is_on_table ?smallbutton)) (increase (total-cost) 50)))
 (:action take_out_small
  :parameters ( ?smallbutton - smallbutton ?gripper - gripper ?slot - slot)
  :precondition (and (is_button_in_slot ?smallbutton ?slot) (is_gripper_empty ?gripper))
  :effect (and (is_grasped ?smallbutton ?gripper) (is_slot_empty ?slot) (not (is_button_in_slot ?smallbutton ?slot)) (not (is_gripper_empty ?gripper)) (increase (total-cost) 50)))
)
