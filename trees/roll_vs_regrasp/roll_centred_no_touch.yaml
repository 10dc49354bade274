# Roll with the pinch centred, without touch (not one of the paper's conditions): as
# roll_open_loop, with roll_closed_loop's grip adjustment from the base joints
# (centre_pinch) but no use of the felt contact. Beside the two, it tells what touch adds
# to rolling and what the grip adjustment does.
version: 1
main: roll_centred_no_touch
scene: prism
scorer: prism_turn
description: turn the prism about its vertical axis by rolling, the pinch centred from the base joints, without touch
blackboard:
  grip_force_n: 5.0
  pivot_rad: 1.53               # roller axes vertical to within the pivots' homing errors (2 deg): 1.57 would stop a pivot whose zero is off towards it at its 90 deg stop
  turn_rad_s: [0.0, 0.0, 1.0]   # about frame O's z: the vertical
  turn_duration_s: 6.0          # 0.95 revolutions if nothing slips; trrg-experiment runs longer
  pinch_stiffness_n_m: 300.0    # grip force split per metre the pinch is off the mid-plane
trees:
  roll_centred_no_touch:
    parallel:
      policy: success_on_one
      children:
        - feel_contact_location: {finger: A}
        - sequence:
            children:
              - pivot: {angle_rad: "{pivot_rad}", timeout_s: 3.0}
              - grasp: {force_n: "{grip_force_n}", timeout_s: 3.0}
              - parallel:
                  policy: success_on_one
                  children:
                    - centre_pinch: {stiffness_n_m: "{pinch_stiffness_n_m}"}
                    - set_object_twist:
                        name: turn
                        rotation_rad_s: "{turn_rad_s}"
                        duration_s: "{turn_duration_s}"
              - stop_rollers: {}
